void casadi_mtimes_dense(const casadi_real* x, casadi_int nrow_x, casadi_int ncol_x,
    const casadi_real* y, casadi_int ncol_y, casadi_real* z, casadi_int tr) {
  /* heli_sym.c_runtime (mtimes-dense): CasADi's loop with four entries of z at a time, each in a running sum
     of its own that adds the same products in the same order (the same z bit for bit); CasADi's form adds into
     z in memory, one entry after the other, so every addition waited for the one before. */
  casadi_int i, j, k;
  casadi_real s0, s1, s2, s3, yk;
  if (tr) {  /* the transposed product: CasADi's loop as it was */
    for (i=0; i<ncol_y; ++i) {
      for (j=0; j<ncol_x; ++j) {
        for (k=0; k<nrow_x; ++k) {
          z[j + i*ncol_x] += x[k + j*nrow_x] * y[k + i*nrow_x];
        }
      }
    }
  } else {
    for (i=0; i<ncol_y; ++i) {
      const casadi_real* yi = y + i*ncol_x;
      casadi_real* zi = z + i*nrow_x;
      for (j=0; j+3<nrow_x; j+=4) {
        s0 = zi[j]; s1 = zi[j+1]; s2 = zi[j+2]; s3 = zi[j+3];
        for (k=0; k<ncol_x; ++k) {
          const casadi_real* xk = x + j + k*nrow_x;
          yk = yi[k];
          s0 += xk[0] * yk; s1 += xk[1] * yk; s2 += xk[2] * yk; s3 += xk[3] * yk;
        }
        zi[j] = s0; zi[j+1] = s1; zi[j+2] = s2; zi[j+3] = s3;
      }
      for (; j<nrow_x; ++j) {
        s0 = zi[j];
        for (k=0; k<ncol_x; ++k) s0 += x[j + k*nrow_x] * yi[k];
        zi[j] = s0;
      }
    }
  }
}
