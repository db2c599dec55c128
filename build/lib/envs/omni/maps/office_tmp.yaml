# TMP-RL office domain (planners/tmp_rl.py): rooms (a representative cell each), doors (their three
# cells, 0.75 m for the base's 0.185 m disc; the two rooms they join; the probability that they are
# open), corridor crowds (the largest factor on the time of crossing), the wait at a closed door, and
# the time of one movement primitive.
map: office_tmp.txt
rooms:
  r1: [6, 6]
  r2: [6, 18]
  r3: [6, 31]
  r4: [6, 42]
  r5: [25, 7]
  r6: [25, 19]
  r7: [25, 31]
  r8: [25, 43]
  cw: [16, 12]
  ce: [16, 36]
doors:
  d1:
    cells:
    - [12, 5]
    - [12, 6]
    - [12, 7]
    rooms: [r1, cw]
    p_open: 0.9
  d2:
    cells:
    - [12, 17]
    - [12, 18]
    - [12, 19]
    rooms: [r2, cw]
    p_open: 0.5
  d3:
    cells:
    - [12, 29]
    - [12, 30]
    - [12, 31]
    rooms: [r3, ce]
    p_open: 0.9
  d4:
    cells:
    - [12, 41]
    - [12, 42]
    - [12, 43]
    rooms: [r4, ce]
    p_open: 0.8
  d5:
    cells:
    - [19, 5]
    - [19, 6]
    - [19, 7]
    rooms: [r5, cw]
    p_open: 0.9
  d6:
    cells:
    - [19, 17]
    - [19, 18]
    - [19, 19]
    rooms: [r6, cw]
    p_open: 0.9
  d7:
    cells:
    - [19, 29]
    - [19, 30]
    - [19, 31]
    rooms: [r7, ce]
    p_open: 0.9
  d8:
    cells:
    - [19, 41]
    - [19, 42]
    - [19, 43]
    rooms: [r8, ce]
    p_open: 0.9
  d12:
    cells:
    - [5, 12]
    - [6, 12]
    - [7, 12]
    rooms: [r1, r2]
    p_open: 0.1
  d23:
    cells:
    - [5, 24]
    - [6, 24]
    - [7, 24]
    rooms: [r2, r3]
    p_open: 0.1
  d34:
    cells:
    - [5, 36]
    - [6, 36]
    - [7, 36]
    rooms: [r3, r4]
    p_open: 0.6
  d67:
    cells:
    - [25, 24]
    - [26, 24]
    - [27, 24]
    rooms: [r6, r7]
    p_open: 0.7
  p0:
    cells:
    - [15, 24]
    - [16, 24]
    - [17, 24]
    rooms: [cw, ce]
    p_open: 1.0
crowds: {cw: 1.5, ce: 1.2}
closed_wait_s: 120.0
seconds_per_primitive: 10.0
