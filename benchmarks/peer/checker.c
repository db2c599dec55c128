/* The shared collision model for one configuration, in C: OMPL's state validity checker when numba
 * is not installed (benchmarks/ompl_peer.py compiles this with the system's cc and loads it with
 * ctypes). Same frames, spheres, capsules, self pairs and margin as robots.collision. */
#include <math.h>

static void matmul4(const double *a, const double *b, double *out) {
    for (int i = 0; i < 4; i++)
        for (int j = 0; j < 4; j++) {
            double acc = 0.0;
            for (int k = 0; k < 4; k++) acc += a[4 * i + k] * b[4 * k + j];
            out[4 * i + j] = acc;
        }
}

static void apply(const double *f, const double *x, double *out) {
    for (int i = 0; i < 3; i++) out[i] = f[4 * i] * x[0] + f[4 * i + 1] * x[1] + f[4 * i + 2] * x[2] + f[4 * i + 3];
}

static double dot3(const double *a, const double *b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
static double clamp01(double x) { return x < 0.0 ? 0.0 : (x > 1.0 ? 1.0 : x); }

static double segment_distance(const double *p0, const double *p1, const double *q0, const double *q1) {
    double d1[3], d2[3], r[3];
    for (int i = 0; i < 3; i++) { d1[i] = p1[i] - p0[i]; d2[i] = q1[i] - q0[i]; r[i] = p0[i] - q0[i]; }
    double a = dot3(d1, d1), e = dot3(d2, d2), f = dot3(d2, r), c = dot3(d1, r), b = dot3(d1, d2);
    double denom = a * e - b * b, big = a * e > 1e-12 ? a * e : 1e-12;
    double s = denom > 1e-12 * big ? clamp01((b * f - c * e) / denom) : 0.0;
    double t = e > 1e-12 ? (b * s + f) / e : 0.0;
    double tc = clamp01(t);
    if (t != tc) s = a > 1e-12 ? clamp01((b * tc - c) / a) : 0.0;
    double diff[3];
    for (int i = 0; i < 3; i++) diff[i] = p0[i] + s * d1[i] - (q0[i] + tc * d2[i]);
    return sqrt(dot3(diff, diff));
}

/* 1 when q is within margin of a box, the floor or itself */
int in_collision(const double *q, const double *boxes, int n_boxes, double floor_z, double margin,
                 const long *frame, const double *local, const double *radius, int n_spheres,
                 const long *cap_frame, const double *cap_ends, const double *cap_radius, int n_caps,
                 const long *pairs, int n_pairs, const double *dh_a, const double *dh_d, const double *dh_alpha,
                 double hand_yaw, int floor_from) {
    double frames[9][16], t[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1}, link[16], tmp[16];
    for (int k = 0; k < 16; k++) frames[0][k] = t[k];
    for (int i = 0; i < 8; i++) {
        double th = i < 7 ? q[i] : 0.0, ca = cos(dh_alpha[i]), sa = sin(dh_alpha[i]), ct = cos(th), st = sin(th);
        double l[16] = {ct, -st, 0, dh_a[i], ca * st, ca * ct, -sa, -sa * dh_d[i], sa * st, sa * ct, ca, ca * dh_d[i],
                        0, 0, 0, 1};
        for (int k = 0; k < 16; k++) link[k] = l[k];
        matmul4(t, link, tmp);
        for (int k = 0; k < 16; k++) t[k] = tmp[k];
        if (i < 7) for (int k = 0; k < 16; k++) frames[i + 1][k] = t[k];
    }
    double c = cos(hand_yaw), s = sin(hand_yaw), yaw[16] = {c, -s, 0, 0, s, c, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
    matmul4(t, yaw, frames[8]);
    double p[3];
    for (int k = 0; k < n_spheres; k++) {
        apply(frames[frame[k]], local + 3 * k, p);
        double dist = 1e9;
        for (int b = 0; b < n_boxes; b++) {
            const double *bx = boxes + 6 * b;
            double out = 0.0, inside = -1e9;
            for (int j = 0; j < 3; j++) {
                double d = fabs(p[j] - bx[j]) - bx[3 + j];
                out += d > 0 ? d * d : 0.0;
                inside = d > inside ? d : inside;
            }
            double sdf = sqrt(out) + (inside < 0 ? inside : 0.0);
            dist = sdf < dist ? sdf : dist;
        }
        if (frame[k] >= floor_from && p[2] - floor_z < dist) dist = p[2] - floor_z;
        if (dist - radius[k] < margin) return 1;
    }
    double ends[64][2][3];
    for (int k = 0; k < n_caps && k < 64; k++)
        for (int e = 0; e < 2; e++) apply(frames[cap_frame[k]], cap_ends + 6 * k + 3 * e, ends[k][e]);
    for (int k = 0; k < n_pairs; k++) {
        long i = pairs[2 * k], j = pairs[2 * k + 1];
        if (segment_distance(ends[i][0], ends[i][1], ends[j][0], ends[j][1]) - cap_radius[i] - cap_radius[j] < margin)
            return 1;
    }
    return 0;
}
