/* Triangle math shared by the CPU backend (compiled as C++) and the OpenCL program (prepended to
 * tri_contacts.cl). C99 over plain doubles: no vector types, no library calls but sqrt and fabs.
 *
 * Conventions: a triangle is 9 doubles (corner 0 xyz, corner 1 xyz, corner 2 xyz), counter-clockwise
 * seen from outside, so its normal (c1-c0) x (c2-c0) points out of the solid.
 */
#ifndef KX_TRIMATH_H
#define KX_TRIMATH_H

#ifdef __OPENCL_VERSION__
#define KX_INLINE inline
#define KX_GLOBAL __global
#else
#include <math.h>
#define KX_INLINE static inline
#define KX_GLOBAL
#endif

typedef struct { double x, y, z; } kx_v3;

KX_INLINE kx_v3 kx_mk(double x, double y, double z) { kx_v3 r; r.x = x; r.y = y; r.z = z; return r; }
KX_INLINE kx_v3 kx_sub(kx_v3 a, kx_v3 b) { return kx_mk(a.x - b.x, a.y - b.y, a.z - b.z); }
KX_INLINE kx_v3 kx_add(kx_v3 a, kx_v3 b) { return kx_mk(a.x + b.x, a.y + b.y, a.z + b.z); }
KX_INLINE kx_v3 kx_scale(kx_v3 a, double s) { return kx_mk(a.x * s, a.y * s, a.z * s); }
KX_INLINE double kx_dot(kx_v3 a, kx_v3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
KX_INLINE kx_v3 kx_cross(kx_v3 a, kx_v3 b) {
  return kx_mk(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x);
}
KX_INLINE double kx_clamp01(double t) { return t < 0.0 ? 0.0 : (t > 1.0 ? 1.0 : t); }

/* Squared distance between segments p0p1 and q0q1 (Ericson, Real-Time Collision Detection 5.1.9). */
KX_INLINE double kx_seg_seg_d2(kx_v3 p0, kx_v3 p1, kx_v3 q0, kx_v3 q1) {
  const kx_v3 d1 = kx_sub(p1, p0), d2 = kx_sub(q1, q0), r = kx_sub(p0, q0);
  const double a = kx_dot(d1, d1), e = kx_dot(d2, d2), f = kx_dot(d2, r);
  double s, t;
  if (a <= 0.0 && e <= 0.0) {
    s = 0.0; t = 0.0;
  } else if (a <= 0.0) {
    s = 0.0; t = kx_clamp01(f / e);
  } else {
    const double c = kx_dot(d1, r);
    if (e <= 0.0) {
      t = 0.0; s = kx_clamp01(-c / a);
    } else {
      const double b = kx_dot(d1, d2), denom = a * e - b * b;
      s = denom > 0.0 ? kx_clamp01((b * f - c * e) / denom) : 0.0;
      t = (b * s + f) / e;
      if (t < 0.0) { t = 0.0; s = kx_clamp01(-c / a); }
      else if (t > 1.0) { t = 1.0; s = kx_clamp01((b - c) / a); }
    }
  }
  const kx_v3 c1 = kx_add(p0, kx_scale(d1, s)), c2 = kx_add(q0, kx_scale(d2, t));
  const kx_v3 w = kx_sub(c1, c2);
  return kx_dot(w, w);
}

/* Closest point of triangle abc to p (Ericson 5.1.5), exact over all Voronoi regions. */
KX_INLINE kx_v3 kx_closest_on_tri(kx_v3 p, kx_v3 a, kx_v3 b, kx_v3 c) {
  const kx_v3 ab = kx_sub(b, a), ac = kx_sub(c, a), ap = kx_sub(p, a);
  const double d1 = kx_dot(ab, ap), d2 = kx_dot(ac, ap);
  if (d1 <= 0.0 && d2 <= 0.0) return a;
  const kx_v3 bp = kx_sub(p, b);
  const double d3 = kx_dot(ab, bp), d4 = kx_dot(ac, bp);
  if (d3 >= 0.0 && d4 <= d3) return b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0) return kx_add(a, kx_scale(ab, d1 / (d1 - d3)));
  const kx_v3 cp = kx_sub(p, c);
  const double d5 = kx_dot(ab, cp), d6 = kx_dot(ac, cp);
  if (d6 >= 0.0 && d5 <= d6) return c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0) return kx_add(a, kx_scale(ac, d2 / (d2 - d6)));
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0)
    return kx_add(b, kx_scale(kx_sub(c, b), (d4 - d3) / ((d4 - d3) + (d5 - d6))));
  const double denom = 1.0 / (va + vb + vc);
  return kx_add(a, kx_add(kx_scale(ab, vb * denom), kx_scale(ac, vc * denom)));
}

KX_INLINE double kx_point_tri_d2(kx_v3 p, kx_v3 a, kx_v3 b, kx_v3 c) {
  const kx_v3 w = kx_sub(p, kx_closest_on_tri(p, a, b, c));
  return kx_dot(w, w);
}

/* Does segment pq cross triangle abc (touching counts)? Signed-volume test, exact for the
 * non-coplanar case; coplanar segments are left to the distance terms. A segment whose ends both lie
 * within rounding of the triangle's plane (1e-10 of the lengths involved) counts as coplanar: there the
 * signs of dp, dq and u, v, w are rounding noise (and differ between compilers that fuse multiply-adds
 * and those that do not), while a coplanar overlap always shows in the distance terms (a vertex inside
 * the other triangle, or two edges crossing). */
KX_INLINE int kx_seg_crosses_tri(kx_v3 p, kx_v3 q, kx_v3 a, kx_v3 b, kx_v3 c) {
  const kx_v3 n = kx_cross(kx_sub(b, a), kx_sub(c, a));
  const double dp = kx_dot(n, kx_sub(p, a)), dq = kx_dot(n, kx_sub(q, a));
  if ((dp > 0.0 && dq > 0.0) || (dp < 0.0 && dq < 0.0) || (dp == 0.0 && dq == 0.0)) return 0;
  const kx_v3 ap = kx_sub(p, a), aq = kx_sub(q, a);
  const double flat = 1e-10 * sqrt(kx_dot(n, n)) * (sqrt(kx_dot(ap, ap)) + sqrt(kx_dot(aq, aq)));
  if (fabs(dp) <= flat && fabs(dq) <= flat) return 0;
  const kx_v3 pq = kx_sub(q, p);
  const double u = kx_dot(pq, kx_cross(kx_sub(a, p), kx_sub(b, p)));
  const double v = kx_dot(pq, kx_cross(kx_sub(b, p), kx_sub(c, p)));
  const double w = kx_dot(pq, kx_cross(kx_sub(c, p), kx_sub(a, p)));
  return (u >= 0.0 && v >= 0.0 && w >= 0.0) || (u <= 0.0 && v <= 0.0 && w <= 0.0);
}

/* Squared distance between triangles P and Q; 0 when they intersect. The closest pair of two
 * disjoint triangles is a vertex-face or an edge-edge pair, so the 6 + 9 terms are exact; an
 * intersection is caught by an edge of one crossing the other. */
KX_INLINE double kx_tri_tri_d2(const kx_v3* P, const kx_v3* Q) {
  double best = 1e300;
  for (int i = 0; i < 3; ++i) {
    const kx_v3 p0 = P[i], p1 = P[(i + 1) % 3], q0 = Q[i], q1 = Q[(i + 1) % 3];
    if (kx_seg_crosses_tri(p0, p1, Q[0], Q[1], Q[2]) || kx_seg_crosses_tri(q0, q1, P[0], P[1], P[2])) return 0.0;
    for (int j = 0; j < 3; ++j) {
      const double d = kx_seg_seg_d2(p0, p1, Q[j], Q[(j + 1) % 3]);
      best = d < best ? d : best;
    }
    const double dp = kx_point_tri_d2(P[i], Q[0], Q[1], Q[2]);
    const double dq = kx_point_tri_d2(Q[i], P[0], P[1], P[2]);
    best = dp < best ? dp : best;
    best = dq < best ? dq : best;
  }
  return best;
}

/* Are triangles P and Q within sqrt(tol2) of each other? The terms of kx_tri_tri_d2, cheapest and
 * likeliest first (vertex-face is the closest feature of coincident surfaces), stopping at the first hit. */
KX_INLINE int kx_tri_tri_within(const kx_v3* P, const kx_v3* Q, double tol2) {
  for (int i = 0; i < 3; ++i) {
    if (kx_point_tri_d2(P[i], Q[0], Q[1], Q[2]) <= tol2) return 1;
    if (kx_point_tri_d2(Q[i], P[0], P[1], P[2]) <= tol2) return 1;
  }
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      if (kx_seg_seg_d2(P[i], P[(i + 1) % 3], Q[j], Q[(j + 1) % 3]) <= tol2) return 1;
  for (int i = 0; i < 3; ++i)
    if (kx_seg_crosses_tri(P[i], P[(i + 1) % 3], Q[0], Q[1], Q[2]) || kx_seg_crosses_tri(Q[i], Q[(i + 1) % 3], P[0], P[1], P[2]))
      return 1;
  return 0;
}

/* Unit normal of a triangle (zero vector when degenerate). */
KX_INLINE kx_v3 kx_tri_normal(const kx_v3* T) {
  const kx_v3 n = kx_cross(kx_sub(T[1], T[0]), kx_sub(T[2], T[0]));
  const double l = sqrt(kx_dot(n, n));
  return l > 0.0 ? kx_scale(n, 1.0 / l) : kx_mk(0.0, 0.0, 0.0);
}

/* Loads triangle f of a mesh given as vertex array V (3 doubles each) and face array F (3 ints). */
KX_INLINE void kx_load_tri(KX_GLOBAL const double* V, KX_GLOBAL const int* F, unsigned f, kx_v3* T) {
  for (int k = 0; k < 3; ++k) {
    const int v = F[3 * f + k];
    T[k] = kx_mk(V[3 * v], V[3 * v + 1], V[3 * v + 2]);
  }
}

/* Applies the rigid transform R (row-major 3x3) + t to a point. */
KX_INLINE kx_v3 kx_xform(const double* Rt, kx_v3 p) {
  return kx_mk(Rt[0] * p.x + Rt[1] * p.y + Rt[2] * p.z + Rt[9], Rt[3] * p.x + Rt[4] * p.y + Rt[5] * p.z + Rt[10],
               Rt[6] * p.x + Rt[7] * p.y + Rt[8] * p.z + Rt[11]);
}

/* The contact test for one candidate pair: triangle a of A (moved by Rt, 12 doubles) and triangle b of B
 * are in contact when they face each other (dot of outward normals <= cos_facing, e.g. -0.5 for 60
 * degrees off exactly opposed) and lie within tol of each other. */
KX_INLINE int kx_pair_in_contact(KX_GLOBAL const double* VA, KX_GLOBAL const int* FA, unsigned a, const double* Rt,
                                 KX_GLOBAL const double* VB, KX_GLOBAL const int* FB, unsigned b, double tol,
                                 double cos_facing) {
  kx_v3 P[3], Q[3];
  kx_load_tri(VA, FA, a, P);
  for (int k = 0; k < 3; ++k) P[k] = kx_xform(Rt, P[k]);
  kx_load_tri(VB, FB, b, Q);
  if (kx_dot(kx_tri_normal(P), kx_tri_normal(Q)) > cos_facing) return 0;
  return kx_tri_tri_within(P, Q, tol * tol);
}

#endif /* KX_TRIMATH_H */
