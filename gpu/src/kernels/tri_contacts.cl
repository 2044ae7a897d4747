/* trimath.h is prepended to this source at build time of the program. */
__kernel void tri_contacts(__global const double* VA, __global const int* FA, __global const double* VB,
                           __global const int* FB, __global const uint* pairs, const uint n,
                           __constant double* Rt_in, const double tol, const double cos_facing,
                           __global uchar* flag_a, __global uchar* flag_b) {
  const uint i = get_global_id(0);
  if (i >= n) return;
  double Rt[12];
  for (int k = 0; k < 12; ++k) Rt[k] = Rt_in[k];
  const uint a = pairs[2 * i], b = pairs[2 * i + 1];
  if (flag_a[a] && flag_b[b]) return; /* both already known to be in contact */
  if (kx_pair_in_contact(VA, FA, a, Rt, VB, FB, b, tol, cos_facing)) {
    flag_a[a] = 1; /* every writer writes 1: the race is benign */
    flag_b[b] = 1;
  }
}
