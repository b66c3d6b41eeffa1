"""heli_sym.c_runtime: the rewritten CasADi helpers compute the same numbers bit for bit."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from heli_sym import c_runtime, jit


def _raw_compiled(fn: ca.Function) -> ca.Function:
    """``fn`` compiled from CasADi's own source (no rewrite): the reference under the same compiler."""
    gen = ca.CodeGenerator(f"{fn.name()}.c", {"with_header": False, "verbose": False})
    gen.add(fn)
    raw = gen.dump().replace(fn.name(), fn.name() + "_raw")
    compiled, _ = jit.compile_source(fn.name() + "_raw", raw)
    return compiled


def _ldl_function(n: int, dense: bool = True) -> ca.Function:
    """x = M \\ b through casadi.solve(..., "ldl") and the LDL' factors, with a dense or a banded M."""
    sp = ca.Sparsity.dense(n, n) if dense else ca.Sparsity.banded(n, 1)
    M, b = ca.MX.sym("M", sp), ca.MX.sym("b", n)
    return ca.Function(f"ldl{n}{'d' if dense else 's'}", [M, b], [ca.solve(M, b, "ldl")])


def _symmetric(n: int, rng: np.random.Generator, dense: bool = True) -> np.ndarray:
    A = rng.normal(size=(n, n))
    M = A @ A.T + n * np.eye(n) if dense else np.diag(rng.uniform(2, 3, n)) + np.diag(np.full(n - 1, 0.5), 1) \
        + np.diag(np.full(n - 1, 0.5), -1)
    return M


def test_the_ldl_rewrite_matches_the_installed_casadi():
    src = jit.generate_source(_ldl_function(6))
    raw = ca.CodeGenerator("x.c", {"with_header": False, "verbose": False})
    raw.add(_ldl_function(6))
    assert "ldl-dense" in c_runtime.rewrites_applied(raw.dump())  # CasADi's text is the one it was written for
    assert "heli_sym.c_runtime (ldl-dense)" in src  # and generate_source put the dense form in
    assert c_runtime.rewrite_runtime(src) == src  # applied once: a second pass changes nothing


def test_a_source_without_the_helper_is_unchanged():
    src = "int main(void) { return 0; }\n"
    assert c_runtime.rewrite_runtime(src) == src
    assert c_runtime.rewrites_applied(src) == []


@pytest.mark.needs_cc
@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 7, 8, 13, 40])
def test_dense_ldl_is_bitwise_casadis(n):
    """Compiled (rewritten helper) against the VM (CasADi's own helper): the same bits, including n % 4 != 0."""
    fn = _ldl_function(n)
    c, raw = jit.compile_function(fn), _raw_compiled(fn)
    assert jit.backend_of(c) == "c" and jit.backend_of(raw) == "c"
    rng = np.random.default_rng(n)
    for _ in range(3):
        M = _symmetric(n, rng)
        M[0, 0] -= 2 * n  # indefinite too: LDL' takes any non-zero pivots
        b = rng.normal(size=n)
        x_vm, x_c, x_raw = (np.array(f(M, b)).ravel() for f in (fn, c, raw))
        assert np.array_equal(x_raw, x_c)  # CasADi's helper and the rewrite, one compiler: the same bits
        assert np.array_equal(x_vm, x_c)  # and the VM's (its library is built without FMA contraction here)
        assert np.allclose(M @ x_c, b, atol=1e-9 * np.abs(M).max() * max(1.0, np.abs(x_c).max()))


@pytest.mark.needs_cc
def test_a_sparse_factor_takes_casadis_loop():
    """A banded factor is not dense: the fallback (CasADi's loop) runs and agrees with the VM exactly."""
    fn = _ldl_function(9, dense=False)
    c = jit.compile_function(fn)
    rng = np.random.default_rng(1)
    M = _symmetric(9, rng, dense=False)
    b = rng.normal(size=9)
    sp = fn.sparsity_in(0)
    Mnz = ca.DM(sp, M[np.array(sp.get_triplet()[0]), np.array(sp.get_triplet()[1])])
    x_vm, x_c = np.array(fn(Mnz, b)).ravel(), np.array(c(Mnz, b)).ravel()
    assert np.array_equal(x_vm, x_c)
    assert np.allclose(M @ x_c, b, atol=1e-12)


def test_the_mtimes_rewrite_matches_the_installed_casadi():
    A, B = ca.MX.sym("A", 5, 3), ca.MX.sym("B", 3, 2)
    raw = ca.CodeGenerator("x.c", {"with_header": False, "verbose": False})
    raw.add(ca.Function("mt", [A, B], [A @ B]))
    assert c_runtime.rewrites_applied(raw.dump()) == ["mtimes-dense"]


@pytest.mark.needs_cc
@pytest.mark.parametrize("shape", [(1, 1, 1), (4, 12, 4), (12, 4, 1), (5, 7, 3), (9, 2, 6), (120, 120, 1)])
def test_dense_products_are_bitwise_casadis(shape):
    """z + A B and z + A' B compiled against the VM: the same bits (CasADi writes A' B as a transpose and a
    plain product, so both run the rewritten non-transposed branch, at two shapes)."""
    m, k, n = shape
    A, At, B, Z = ca.MX.sym("A", m, k), ca.MX.sym("At", k, m), ca.MX.sym("B", k, n), ca.MX.sym("Z", m, n)
    fn = ca.Function(f"mt{m}_{k}_{n}", [A, At, B, Z], [Z + A @ B, Z + At.T @ B])
    c, raw = jit.compile_function(fn), _raw_compiled(fn)
    assert jit.backend_of(c) == "c"
    rng = np.random.default_rng(m * 100 + k * 10 + n)
    args = [rng.normal(size=(m, k)), rng.normal(size=(k, m)), rng.normal(size=(k, n)), rng.normal(size=(m, n))]
    for vm, cc, rr in zip(fn(*args), c(*args), raw(*args)):
        assert np.array_equal(np.array(rr), np.array(cc))
        assert np.array_equal(np.array(vm), np.array(cc))
    assert np.allclose(np.array(c(*args)[0]), args[3] + args[0] @ args[2], rtol=1e-12, atol=1e-12)


def _cpu_has_fma() -> bool:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            return any(line.startswith("flags") and " fma " in f" {line.split(':', 1)[-1].strip()} " for line in f)
    except OSError:
        return False


@pytest.mark.needs_cc
@pytest.mark.skipif(not _cpu_has_fma(), reason="needs an x86-64 processor with FMA (to let a compiler contract)")
def test_the_flags_forbid_contracting_a_multiply_add(tmp_path):
    """With FMA instructions allowed and a GNU mode (which contracts by default), jit's flags still round twice."""
    import ctypes
    import subprocess

    cc = jit.find_compiler()
    c = tmp_path / "fma.c"
    c.write_text("double mad(double a, double b, double c) { return a * b + c; }\n")

    def mad(*extra: str) -> float:
        so = tmp_path / f"fma{len(extra)}.so"
        subprocess.run([cc, *jit.CFLAGS, "-mfma", "-std=gnu99", *extra, str(c), "-o", str(so)], check=True,
                       capture_output=True)
        f = ctypes.CDLL(str(so)).mad
        f.restype, f.argtypes = ctypes.c_double, [ctypes.c_double] * 3
        return f(1 + 2.0**-30, 1 - 2.0**-30, -1.0)  # a*b = 1 - 2^-60: rounded to 1 unless fused

    assert mad() == 0.0  # rounded product, then the sum: what CasADi's virtual machine computes
    assert mad("-ffp-contract=fast") == -(2.0**-60)  # the case the flag rules out (a later flag wins)
