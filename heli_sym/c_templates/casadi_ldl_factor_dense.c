  /* heli_sym.c_runtime (ldl-dense): a dense L (every entry above the diagonal of L' stored) is factorised here, four
     entries of a row of L at a time.  Each entry subtracts the same products in the same order as the loop
     below (CasADi's), so the factors are the same bit for bit; the four running sums are independent, so the
     processor overlaps them instead of waiting for each subtraction in turn. */
  if (lt_colind[n] == n*(n-1)/2) {
    for (c=0; c<n; ++c) {
      casadi_real* lc = lt + lt_colind[c];
      casadi_int r0, q, m, j;
      for (r0=0; r0<c; r0+=4) {
        casadi_real s[4];
        const casadi_real* lr[4];
        m = c - r0 < 4 ? c - r0 : 4;
        for (q=0; q<m; ++q) { s[q] = lc[r0+q]; lr[q] = lt + lt_colind[r0+q]; }
        if (m == 4) {
          casadi_real s0 = s[0], s1 = s[1], s2 = s[2], s3 = s[3], wj;
          const casadi_real *l0 = lr[0], *l1 = lr[1], *l2 = lr[2], *l3 = lr[3];
          for (j=0; j<r0; ++j) {
            wj = w[j];
            s0 -= l0[j]*wj; s1 -= l1[j]*wj; s2 -= l2[j]*wj; s3 -= l3[j]*wj;
          }
          s[0] = s0; s[1] = s1; s[2] = s2; s[3] = s3;
        } else {
          for (q=0; q<m; ++q) for (j=0; j<r0; ++j) s[q] -= lr[q][j]*w[j];
        }
        for (q=0; q<m; ++q) {
          r = r0 + q;
          for (j=r0; j<r; ++j) s[q] -= lr[q][j]*w[j];
          w[r] = s[q];
          lc[r] = s[q]/d[r];
          d[c] -= w[r]*lc[r];
        }
      }
      for (r=0; r<c; ++r) w[r] = 0;
    }
    return;
  }
@CASADI@
