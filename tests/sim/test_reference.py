"""Tests of heli_sym.sim.reference: exact derivatives, conventions, CasADi/numpy agreement, smoothness."""

from __future__ import annotations

import math
import sys

import casadi as ca
import numpy as np
import pytest
import tomli_w

from heli_sym.errors import ConfigError
from heli_sym.sim.reference import (
    PiecewiseReference,
    builtin_reference,
    continuity_class,
    hover_reference,
    maneuver_reference,
    smoothness,
)

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

PI = math.pi
MAN = maneuver_reference()
CUSTOM = PiecewiseReference.from_dict({
    "x": [{"until": 1.5, "expr": "exp(-t)*sin(3*t)"}, {"expr": "t^3/7 - cosh(t/4)"}],
    "y": "sqrt(t**2 + 1)",
    "psi": [{"until": 0.7, "expr": "tanh(t) + atan(t)"}, {"expr": "log(t + 2)*tan(t/5)"}],
})


def _interior(ref, n=40, seed=0):
    """Random times at least 1e-3 away from every breakpoint."""
    ts = np.random.default_rng(seed).uniform(-1.0, 50.0, 4 * n)
    bp = np.array(ref.breakpoints) if ref.breakpoints else np.array([1e9])
    return ts[np.min(np.abs(ts[:, None] - bp[None, :]), axis=1) > 1e-3][:n]


@pytest.mark.parametrize("ref", [MAN, CUSTOM], ids=["maneuver", "custom"])
def test_derivatives_match_central_differences(ref):
    h = 1e-5
    ts = _interior(ref)
    P, psi = ref.evaluate(ts)
    Pp, psip = ref.evaluate(ts + h)
    Pm, psim = ref.evaluate(ts - h)
    fd = (Pp[:, :-1] - Pm[:, :-1]) / (2 * h)
    np.testing.assert_allclose(fd, P[:, 1:], rtol=1e-6, atol=1e-5)
    np.testing.assert_allclose((psip[:, :-1] - psim[:, :-1]) / (2 * h), psi[:, 1:], rtol=1e-6, atol=1e-5)


def test_maneuver_hand_values():
    P, psi = MAN.evaluate(3.0)
    np.testing.assert_allclose(P[:3, 0], [9.0, 6.0, 2.0])
    np.testing.assert_allclose(MAN.evaluate(10.0)[0][2, 0], -2.0)  # 8 < t <= 12 piece
    np.testing.assert_allclose(MAN.evaluate(5.0)[0][1, 1], 10 * PI / 4 * math.cos(3 * PI / 4))
    np.testing.assert_allclose(MAN.evaluate(30.0)[0][0, :2], [84.0, 0.0], atol=1e-12)  # far side of the circle
    np.testing.assert_allclose(MAN.evaluate(25.0)[0][0, :2], [74.0, -10.0], atol=1e-12)
    np.testing.assert_allclose(MAN.evaluate(30.0)[1], [PI, PI / 10, 0.0], atol=1e-12)
    np.testing.assert_allclose(MAN.evaluate(55.0)[1], [2 * PI, 0.0, 0.0])
    np.testing.assert_allclose(MAN.evaluate(55.0)[0][0], [64.0, 0.0, -5.0])
    for t in (-3.0, 0.0, 17.0, 1e4):  # z_r = -5 for all t
        np.testing.assert_array_equal(MAN.evaluate(t)[0][:, 2], [-5.0, 0, 0, 0, 0])


def test_left_piece_holds_at_breakpoints_and_first_piece_before_zero():
    after = lambda t: np.nextafter(t, np.inf)  # noqa: E731
    assert MAN.evaluate(4.0)[0][2, 0] == 2.0 and MAN.evaluate(after(4.0))[0][2, 0] == 0.0
    assert MAN.evaluate(2.0)[0][1, 1] == 0.0
    np.testing.assert_allclose(MAN.evaluate(after(2.0))[0][1, 1], 10 * PI / 4)
    assert MAN.evaluate(20.0)[1][1] == 0.0
    np.testing.assert_allclose(MAN.evaluate(40.0)[1][1], PI / 10)
    assert MAN.evaluate(after(40.0))[1][1] == 0.0
    np.testing.assert_allclose(MAN.evaluate(-1.0)[0][:3, 0], [1.0, -2.0, 2.0])  # t**2 extended


def test_shapes_and_array_matches_scalar():
    P, psi = MAN.evaluate(1.0)
    assert P.shape == (5, 3) and psi.shape == (3,)
    ts = np.array([0.0, 2.0, 4.0, 7.3, 20.0, 33.3, 41.0])
    Pa, psia = MAN.evaluate(ts)
    assert Pa.shape == (7, 5, 3) and psia.shape == (7, 3)
    for i, t in enumerate(ts):
        np.testing.assert_array_equal(Pa[i], MAN.evaluate(t)[0])
        np.testing.assert_array_equal(psia[i], MAN.evaluate(t)[1])
    assert hover_reference().evaluate(ts)[0].shape == (7, 5, 3)
    assert not hover_reference().evaluate(ts)[0].any() and not hover_reference().evaluate(3.0)[1].any()
    assert MAN.breakpoints == (2.0, 4.0, 8.0, 10.0, 12.0, 20.0, 40.0)


@pytest.mark.parametrize("ref", [MAN, CUSTOM], ids=["maneuver", "custom"])
@pytest.mark.parametrize("sym", [ca.SX, ca.MX], ids=["SX", "MX"])
def test_casadi_agrees_with_numpy(ref, sym):
    t = sym.sym("t")
    P, psi = ref.casadi(t)
    assert P.shape == (15, 1) and psi.shape == (3, 1) and isinstance(P, sym)
    f = ca.Function("ref", [t], [P, psi])
    bp = np.array(ref.breakpoints)
    ts = np.concatenate([np.linspace(-2, 60, 157), bp, np.nextafter(bp, np.inf), np.nextafter(bp, -np.inf)])
    for tk in ts:
        Pc, psic = f(tk)
        Pn, psin = ref.evaluate(tk)
        np.testing.assert_allclose(np.array(Pc).ravel(), Pn.ravel(), rtol=1e-12, atol=1e-12, err_msg=f"t={tk}")
        np.testing.assert_allclose(np.array(psic).ravel(), psin, rtol=1e-12, atol=1e-12, err_msg=f"t={tk}")


def test_casadi_ordering_and_numeric_input():
    P, psi = MAN.casadi(3.0)
    np.testing.assert_allclose(np.array(P).ravel()[[0, 3, 6]], [9.0, 6.0, 2.0])  # x, x', x''
    np.testing.assert_allclose(np.array(P).ravel()[2], -5.0)
    P, _ = hover_reference().casadi(ca.SX.sym("t"))
    assert P.shape == (15, 1)


def test_maneuver_smoothness_is_computed():
    found = smoothness(MAN)
    where = {(f["axis"], f["t"]): f for f in found}
    assert sorted(t for a, t in where if a == "y") == [2.0, 10.0, 20.0, 40.0]
    assert sorted(t for a, t in where if a == "x") == [4.0, 8.0, 12.0, 20.0, 40.0]
    assert sorted(t for a, t in where if a == "psi") == [20.0, 40.0]
    assert not any(a == "z" for a, _ in where)
    assert all(where[("y", t)]["first_discontinuous_order"] == 1 for t in (2.0, 10.0, 20.0, 40.0))
    assert all(where[("x", t)]["first_discontinuous_order"] == 2 for t in (4.0, 8.0, 12.0, 20.0, 40.0))
    assert all(where[("psi", t)]["first_discontinuous_order"] == 1 for t in (20.0, 40.0))
    np.testing.assert_allclose(where[("y", 2.0)]["jumps"][1], 10 * PI / 4)
    np.testing.assert_allclose(where[("y", 20.0)]["jumps"][1], -PI)
    np.testing.assert_allclose(where[("x", 4.0)]["jumps"][2], -2.0)
    np.testing.assert_allclose(where[("x", 20.0)]["jumps"][2], PI**2 / 10)
    np.testing.assert_allclose(where[("psi", 40.0)]["jumps"][1], -PI / 10)
    assert 3 not in where[("x", 4.0)]["jumps"]  # polynomial pieces: x''' is 0 on both sides
    assert {a: continuity_class(MAN, a) for a in ("x", "y", "z", "psi")} == {"x": 1, "y": 0, "z": 4, "psi": 0}
    assert not any(f["axis"] == "x" for f in smoothness(MAN, max_order=1))


def test_continuity_class_of_custom_references():
    cubic = PiecewiseReference.from_dict({"x": [{"until": 1.0, "expr": 0}, {"expr": "(t - 1)**3"}],
                                          "y": [{"until": 1.0, "expr": 0}, {"expr": 1}],
                                          "z": [{"until": 1.0, "expr": "t"}, {"expr": "t"}]})
    assert continuity_class(cubic, "x") == 2
    assert smoothness(cubic)[0]["jumps"] == {3: 6.0}
    assert continuity_class(cubic, "y") == -1
    assert continuity_class(cubic, "z") == 4 and continuity_class(cubic, "x", max_order=2) == 2


def test_round_trip_through_toml():
    for ref in (MAN, CUSTOM, hover_reference()):
        text = tomli_w.dumps({"reference": ref.to_dict()})
        back = PiecewiseReference.from_dict(tomllib.loads(text)["reference"])
        assert back == ref
        ts = np.linspace(-1, 55, 301)
        for a, b in zip(back.evaluate(ts), ref.evaluate(ts)):
            np.testing.assert_array_equal(a, b)
    assert MAN != hover_reference() and MAN != CUSTOM


def test_user_toml_reference():
    spec = tomllib.loads('x = [{until = 4.0, expr = "t**2"}, {expr = "8*t - 16"}]\nz = -2.5\n')
    ref = PiecewiseReference.from_dict(spec)
    np.testing.assert_allclose(ref.evaluate(5.0)[0][:2, 0], [24.0, 8.0])
    np.testing.assert_allclose(ref.evaluate(5.0)[0][0], [24.0, 0.0, -2.5])
    assert ref.breakpoints == (4.0,)


def test_builtin_reference_lookup():
    assert builtin_reference("maneuver") == MAN
    assert builtin_reference("hover") == hover_reference()
    with pytest.raises(ConfigError, match="hover, maneuver"):
        builtin_reference("circle")


BAD_SPECS = [
    ({"w": "t"}, "unknown axis 'w'"),
    ({"x": [{"expr": "foo*t"}]}, r"reference\.x\[0\].*unknown name 'foo'"),
    ({"x": [{"expr": "__import__('os').system('true')"}]}, r"reference\.x\[0\]"),
    ({"y": [{"until": 1.0, "expr": "t"}, {"expr": "t.real"}]}, r"reference\.y\[1\].*Attribute"),
    ({"x": [{"expr": "(lambda: 1)()"}]}, r"reference\.x\[0\]"),
    ({"x": [{"expr": "2t"}]}, r"reference\.x\[0\].*cannot parse"),
    ({"x": [{"expr": "sin(t, 1)"}]}, r"reference\.x\[0\].*one-argument"),
    ({"x": [{"expr": "Abs(t)"}]}, r"reference\.x\[0\]"),
    ({"x": [{"expr": "1/0"}]}, r"reference\.x\[0\].*finite"),
    ({"psi": [{"expr": "sqrt(-1)"}]}, r"reference\.psi\[0\].*finite"),
    ({"x": [{"expr": "9**9**9"}]}, r"reference\.x\[0\].*exponent"),
    ({"x": [{"expr": "((99**99)**99)**99"}]}, r"reference\.x\[0\].*constant part is not a finite real"),
    ({"x": [{"expr": "99**(99*99*99*99)"}]}, r"reference\.x\[0\].*exponent must be at most 100 in size, got 9\.6"),
    ({"x": [{"expr": "sin(exp(exp(100)))*t"}]}, r"reference\.x\[0\].*constant part is not a finite real"),
    ({"x": [{"expr": "sin(10.0**(99*99*99*99))*t"}]}, r"reference\.x\[0\].*exponent must be at most 100"),
    ({"z": [{"expr": 10**400}]}, r"reference\.z\[0\].*integer of 401 digits is beyond 2\^53"),
    ({"x": [{"expr": "sin(sin(sin(sin(sin(t)))))"}]}, r"reference\.x\[0\].*nested too deeply \(5 calls"),
    # a long chain is a deep tree: the error says so and how to write it (it named a limit the docs did not state)
    ({"x": [{"expr": "+".join(["t"] * 250)}]}, r"reference\.x\[0\].*syntax tree is 251 deep, limit 60; .*a chain "
                                               r"t\+t\+\.\.\.\+t of n terms is n \+ 1 deep\): group a long chain"),
    ({"x": [{"expr": "9" * 30 + "*t"}]}, r"reference\.x\[0\].*integer of 30 digits is beyond 2\^53"),
    ({"x": [{"expr": "99**9*t"}]}, r"reference\.x\[0\].*exact number beyond 2\^53 \(913517247483640899\)"),
    ({"x": [{"expr": "1/99**9"}]}, r"reference\.x\[0\].*beyond 2\^53 \(1 / 913517247483640899\)"),
    ({"x": [{"expr": "*".join(f"sin({k}*t)" for k in range(1, 40))}]}, r"reference\.x\[0\].*too complex.*order 1"),
    ({"x": [*({"until": k + 1.0, "expr": "t"} for k in range(50)), {"expr": "1"}]}, r"reference\.x: 51 pieces, at most 50"),
    ({a: [*({"until": k + 1.0, "expr": f"sin(sin(sin(sin({k}*t))))"} for k in range(1, 8)), {"expr": "0"}]
      for a in ("x", "y", "z", "psi")}, r"reference\.\w+\[\d\].*more than 20000 operations together"),
    ({"x": [{"expr": "'t'"}]}, r"reference\.x\[0\].*not a real number"),
    ({"x": [{"expr": ""}]}, r"reference\.x\[0\]"),
    ({"x": [{"expr": True}]}, r"reference\.x\[0\]"),
    ({"x": [{"expr": float("nan")}]}, r"reference\.x\[0\].*finite"),
    ({"x": [{"until": 4.0, "expr": "t"}, {"until": 3.0, "expr": "1"}, {"expr": "2"}]}, r"reference\.x\[1\]\.until"),
    ({"x": [{"until": 4.0, "expr": "t"}, {"until": 4.0, "expr": "1"}, {"expr": "2"}]}, r"reference\.x\[1\]\.until"),
    ({"x": [{"until": 0.0, "expr": "t"}, {"expr": "1"}]}, r"reference\.x\[0\]\.until"),
    ({"x": [{"until": True, "expr": "t"}, {"expr": "1"}]}, r"reference\.x\[0\]\.until"),
    ({"x": [{"until": float("inf"), "expr": "t"}, {"expr": "1"}]}, r"reference\.x\[0\]\.until"),
    ({"x": [{"until": 2.0, "expr": "t"}]}, r"reference\.x\[0\].*last piece"),
    ({"x": [{"expr": "t"}, {"expr": "1"}]}, r"reference\.x\[0\].*needs 'until'"),
    ({"z": [{"until": 2.0}, {"expr": "1"}]}, r"reference\.z\[0\].*missing 'expr'"),
    ({"z": [{"expr": "1", "when": 3}]}, r"reference\.z\[0\].*unknown key 'when'"),
    ({"z": []}, r"reference\.z"),
    ({"z": {"expr": "1"}}, r"reference\.z"),
    ({"z": ["1"]}, r"reference\.z\[0\]"),
    ("t**2", "expected a table"),
]


@pytest.mark.parametrize("spec,match", BAD_SPECS, ids=[str(i) for i in range(len(BAD_SPECS))])
def test_bad_reference_specs_raise_config_error(spec, match):
    with pytest.raises(ConfigError, match=match) as info:
        PiecewiseReference.from_dict(spec)
    assert "\n" not in str(info.value)


def test_a_long_chain_grouped_as_the_depth_error_says_is_accepted():
    from heli_sym.sim.reference import MAX_TREE_DEPTH, T, parse_expression

    assert len("+".join(["t"] * 200)) <= 500  # as a chain, 201 deep
    grouped = "+".join("(" + "+".join(["t"] * 25) + ")" for _ in range(8))  # the same 200 terms, 34 deep
    assert len(grouped) <= 500 and parse_expression(grouped, "x") == 200 * T
    assert parse_expression("+".join(["t"] * (MAX_TREE_DEPTH - 1)), "x") == (MAX_TREE_DEPTH - 1) * T


def test_bad_call_arguments():
    with pytest.raises(ConfigError):
        smoothness(MAN, max_order=5)
    with pytest.raises(ConfigError):
        continuity_class(MAN, "w")
    with pytest.raises(ConfigError):
        MAN.evaluate(np.zeros((2, 2)))
    with pytest.raises(ConfigError):
        MAN.casadi(ca.SX.sym("t", 2))


@pytest.mark.parametrize("text, want", [("t^2 + t^3", "t**2 + t**3"), ("3*t^2 - 2*t^3", "3*t**2 - 2*t**3"),
                                        ("(t**2+1)**2", "(t**2 + 1)**2"), ("t^2*200", "200*t**2"),
                                        ("sin(t**2)**2", "sin(t**2)**2"), ("(1 - exp(-t**2))**2", "(1 - exp(-t**2))**2")])
def test_powers_of_t_in_either_spelling_parse_as_written(text, want):
    import sympy as sp

    from heli_sym.sim.reference import T, parse_expression

    assert sp.simplify(parse_expression(text, "x") - sp.sympify(want, locals={"t": T})) == 0
