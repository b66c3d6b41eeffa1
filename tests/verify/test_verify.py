"""Tests of heli_sym.verify.run: aggregation, paper findings, corrections, table, exit code."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from heli_sym.verify.claims import derive
from heli_sym.errors import ParameterError
from heli_sym.params import CORRECTIONS, GainSet, SurfaceGains, dump_gains, load_gains
from heli_sym.verify.run import correction_checks, format_table, verify, verify_exit_code


def _by_id(result):
    return {c["id"]: c for c in result["checks"]}


@pytest.fixture(scope="module")
def printed():
    return verify("paper-printed")


@pytest.fixture(scope="module")
def default():
    return verify("default")


def test_result_structure_and_json(default):
    assert set(default) == {"gains", "checks", "summary", "corrections"}
    assert default["gains"]["name"] == "default"
    assert default["gains"]["surface"]["Lambda2"] == [27.0, 27.0, 27.0]
    assert set(default["summary"]) == {"pass", "fail", "warn"}
    assert sum(default["summary"].values()) == len(default["checks"])
    ids = [c["id"] for c in default["checks"]]
    assert len(ids) == len(set(ids))
    json.dumps(default)


def test_printed_set_fails_on_the_surface(printed):
    assert printed["summary"]["fail"] > 0
    assert verify_exit_code(printed) == 1
    failing = {c["id"] for c in printed["checks"] if c["status"] == "fail"}
    assert {"hurwitz.position.x", "hurwitz.position.y", "hurwitz.position.z"} <= failing
    assert printed["corrections"] == []
    assert not any(c["id"].startswith("correction.") for c in printed["checks"])


def _companion_eigenvalues(l1, l2, l3):
    """Eigenvalues of [[0, 1, 0], [0, 0, 1], [-l1, -l2, -l3]] (eq. 45 per axis), independent of heli_sym."""
    eig = np.linalg.eigvals(np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-l1, -l2, -l3]]))
    return sorted(eig, key=lambda z: (z.real, -z.imag))


def test_printed_hurwitz_reason_names_the_polynomial_and_the_violated_routh_condition(printed):
    checks = _by_id(printed)
    sf = printed["gains"]["surface"]
    for j, axis in enumerate("xyz"):
        c = checks[f"hurwitz.position.{axis}"]
        assert c["detail"] == (f"s^3 + s^2 + 9 s + 27 not Hurwitz: violates -lambda_1{axis} + lambda_2{axis}*lambda_3{axis} > 0 "
                               "(Routh column 1, 1, -18, 27); roots -2.271, 0.6356+3.389j, 0.6356-3.389j")
        assert c["data"]["polynomial"] == f"lambda_1{axis} + lambda_2{axis}*s + lambda_3{axis}*s**2 + s**3"
        assert c["data"]["values"] == {f"lambda_1{axis}": 27.0, f"lambda_2{axis}": 9.0, f"lambda_3{axis}": 1.0}
        # the eigenvalue cross-check: the eigenvalues of the numeric A, computed here independently
        want = _companion_eigenvalues(sf["Lambda1"][j], sf["Lambda2"][j], sf["Lambda3"][j])
        assert np.allclose([complex(*z) for z in c["data"]["eigenvalues"]], want, rtol=1e-9, atol=1e-12)
        assert np.allclose([complex(*z) for z in c["data"]["roots"]], want, rtol=1e-9, atol=1e-12)
        assert c["data"]["eig_hurwitz"] is False and c["data"]["routh_hurwitz"] is False
        assert c["data"]["condition_holds"] == [True, True, False, True]
    yaw = checks["hurwitz.yaw"]
    assert yaw["status"] == "pass" and yaw["detail"] == "s + 1: Routh column 1, 1 all > 0; roots -1"
    assert yaw["data"]["eigenvalues"] == [[-1.0, 0.0]] and yaw["data"]["eig_hurwitz"] is True


def test_default_hurwitz_reason_and_eigenvalue_cross_check(default):
    checks = _by_id(default)
    for axis in "xyz":
        c = checks[f"hurwitz.position.{axis}"]
        assert c["status"] == "pass"
        assert c["detail"] == "s^3 + 9 s^2 + 27 s + 27: Routh column 1, 9, 24, 27 all > 0; roots -3, -3, -3"
        eig = [complex(*z) for z in c["data"]["eigenvalues"]]
        # a triple root: numpy's eigenvalues scatter by ~eps^(1/3) around -3
        assert np.allclose(eig, _companion_eigenvalues(27.0, 27.0, 9.0), atol=1e-9)
        assert np.allclose(eig, [-3.0] * 3, atol=1e-3) and max(z.real for z in eig) < -2.99
        assert c["data"]["roots"] == [[-3.0, 0.0]] * 3  # exact: from the square-free factor (s + 3)
        assert c["data"]["eig_hurwitz"] is True and c["data"]["routh_hurwitz"] is True
    assert checks["csmc.K_P.positive_definite"]["detail"] == "K_P = diag(5, 15, 20): smallest eigenvalue 5 > 0"
    assert checks["csmc.alpha1"]["detail"] == "alpha_1 = 0.8 in (0, 1)"


def test_default_set_has_no_fail(default):
    non_ftdo = [c for c in default["checks"] if not c["id"].startswith("ftdo.")]
    assert [c["id"] for c in non_ftdo if c["status"] == "fail"] == []
    # the FTDO module is present: its checks run fully and (computed) do not fail either
    ftdo = [c for c in default["checks"] if c["id"].startswith("ftdo.")]
    assert any(c["id"] == "ftdo.d1.convergence" for c in ftdo)
    assert [c["id"] for c in ftdo if c["status"] == "fail"] == []
    assert verify_exit_code(default) == 0


def test_claims_are_included_and_failing_ones_become_paper_warnings(default):
    checks = _by_id(default)
    claims = derive(load_gains("default").helicopter).claims
    assert claims, "derivation produced no claims"
    n_failed = 0
    for cl in claims:
        got = checks[cl.id]
        assert cl.id.startswith("claim.")
        if cl.status == "fail":
            n_failed += 1
            assert got["status"] == "warn"
            assert got["detail"] == "paper: " + cl.detail
            assert got["data"]["claim_status"] == "fail"
        else:
            assert got["status"] == cl.status and not got["detail"].startswith("paper: ")
    assert n_failed > 0  # the paper has printed equations that differ from the derivation


def test_proof_findings_are_paper_warnings(default):
    checks = _by_id(default)
    for cid in ("proof.eq38.lambda", "proof.eq47.lambda"):
        c = checks[cid]
        assert c["status"] == "warn" and c["detail"].startswith("paper: violated")
        assert c["data"]["claim_status"] == "fail"


def test_include_claims_false_drops_only_the_claims(default):
    r = verify("default", include_claims=False)
    assert not any(c["id"].startswith("claim.") for c in r["checks"])
    claims = [c for c in default["checks"] if c["id"].startswith("claim.")]
    assert claims  # there was something to leave out
    assert r["checks"] == [c for c in default["checks"] if not c["id"].startswith("claim.")]


def test_verify_again_gives_the_same_checks(default):  # timings belong in the benchmark, not here
    assert verify("default") == default


def test_correction_checks_for_default(default):
    checks = _by_id(default)
    assert [(c["section"], c["field"]) for c in default["corrections"]] == [(s, f) for s, f, _, _ in CORRECTIONS]
    for section, field, value, _ in CORRECTIONS:
        c = checks[f"correction.{section}.{field}"]
        assert c["data"]["corrected"] == list(value)
        assert c["data"]["holds"]["printed"] is False and c["data"]["holds"]["corrected"] is True
        assert c["data"]["runs"]["printed"]["hurwitz.position.x"]["status"] == "fail"
        assert c["data"]["runs"]["corrected"]["hurwitz.position.x"]["status"] == "pass"
    # Lambda3 alone is necessary: s^3 + s^2 + 27 s + 27 is marginal
    assert checks["correction.surface.Lambda3"]["status"] == "pass"
    # Lambda2 alone is not: s^3 + 9 s^2 + 9 s + 27 is Hurwitz (81 > 27)
    l2 = checks["correction.surface.Lambda2"]
    assert l2["status"] == "warn" and l2["data"]["holds"]["only_this_reverted"] is True
    assert l2["detail"] == ("printed Lambda2=9 (all): hurwitz.position.x/y/z fail; corrected 27 (all): pass; "
                            "but reverting only Lambda2 still passes: not needed on its own")
    assert checks["correction.surface.Lambda3"]["detail"] == (
        "printed Lambda3=1 (all): hurwitz.position.x/y/z fail; corrected 9 (all): pass; "
        "reverting only Lambda3: hurwitz.position.x/y/z fail (needed)")


def test_correction_not_justified_is_a_fail():
    # with Lambda1 = 5 the printed Lambda2 = 9, Lambda3 = 1 already give a Hurwitz polynomial (9 > 5)
    gs = load_gains("default")
    gs = gs.replace(surface=dataclasses.replace(gs.surface, Lambda1=(5.0, 5.0, 5.0)))
    checks = {c.id: c for c in correction_checks(gs)}
    assert checks["correction.surface.Lambda2"].status == "fail"
    assert checks["correction.surface.Lambda3"].status == "fail"


def test_gainset_and_toml_inputs(tmp_path):
    gs = GainSet(name="mine", surface=SurfaceGains(Lambda1=(6.0,) * 3, Lambda2=(11.0,) * 3, Lambda3=(6.0,) * 3))
    r = verify(gs, include_claims=False)
    assert r["gains"]["name"] == "mine" and verify_exit_code(r) == 0
    assert _by_id(r)["hurwitz.position.y"]["status"] == "pass"
    path = tmp_path / "gains.toml"
    path.write_text(dump_gains(load_gains("paper-printed")))
    r2 = verify(path, include_claims=False)
    assert r2["gains"]["name"] == str(path) and _by_id(r2)["hurwitz.position.x"]["status"] == "fail"


def test_toml_with_unknown_key_raises(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text('[surface]\nLambda9 = [1.0, 2.0, 3.0]\n')
    with pytest.raises(ParameterError, match="Lambda9"):
        verify(path)
    with pytest.raises(ParameterError):
        verify("no-such-set")


def test_exit_code_follows_checks():
    assert verify_exit_code({"checks": [{"status": "pass"}, {"status": "warn"}]}) == 0
    assert verify_exit_code({"checks": [{"status": "pass"}, {"status": "fail"}]}) == 1


def _columns(text: str) -> list[tuple[str, str, str, str]]:
    """(id, title, status, reason) of every row of a table, continuation lines joined."""
    lines = text.splitlines()
    head = lines[0]
    cut = [0, head.index("title"), head.index("status"), head.index("reason")]
    rows: list[list[str]] = []
    for line in lines[2:]:
        if not line.strip():
            break
        parts = [line[a:b] for a, b in zip(cut, cut[1:] + [None])]
        if parts[2].strip():
            rows.append(["", "", "", ""])
        for k, part in enumerate(parts):
            rows[-1][k] += "".join(part.split())
    return [tuple(r) for r in rows]


def test_format_table_escapes_a_tab_in_the_gains_path_as_it_escapes_an_esc():
    """The wrap made a tab in the --gains path a space (an ESC in it came out as \\x1b)."""
    check = {"id": "a.b", "title": "one\ttitle", "status": "pass", "detail": "read g\tx\nfile"}
    text = format_table({"checks": [check], "summary": {"pass": 1}, "gains": {"name": "my\tgains\x1b.toml"}}, width=200)
    assert "gains my\\tgains\\x1b.toml: 1 checks" in text and "one\\ttitle" in text and "read g\\tx\\nfile" in text
    assert "\t" not in text and "\x1b" not in text


@pytest.mark.parametrize("columns", [220, 80])
def test_format_table_wraps_to_the_terminal_and_never_cuts(printed, monkeypatch, columns):
    monkeypatch.setenv("COLUMNS", str(columns))
    text = format_table(printed)
    lines = text.splitlines()
    assert max(len(line) for line in lines) <= columns
    assert "…" not in text
    assert lines[0].split() == ["id", "title", "status", "reason"]
    rows = _columns(text)
    assert len(rows) == len(printed["checks"])
    squash = lambda t: "".join(str(t).split())  # noqa: E731 - wrapping may break inside long words
    for (i, t, st, r), c in zip(rows, printed["checks"]):
        assert (i, t, st, r) == (squash(c["id"]), squash(c["title"]), c["status"], squash(c["detail"]))
    row = next(line for line in lines if line.startswith("hurwitz.position.x "))
    assert " fail " in row
    n = printed["summary"]
    assert "".join(lines[-2:]).startswith("gains paper-printed:")
    assert f"{len(printed['checks'])} checks: {n['pass']} pass, {n['fail']} fail, {n['warn']} warn" in " ".join(lines[-2:])
    assert n["pass"] + n["fail"] + n["warn"] == len(printed["checks"])
    if columns == 220:  # a wide terminal shows long reasons on fewer lines than a narrow one
        assert len(lines) < len(format_table(printed, width=80).splitlines())


def test_format_table_keeps_a_long_gains_path_whole_in_its_summary_line():
    """A path longer than the line was broken mid-name (a deep pytest folder under xdist split it)."""
    check = {"id": "x", "title": "t", "status": "pass", "detail": "d"}
    path = "/tmp/" + "deep-folder/" * 12 + "g.toml"
    text = format_table({"checks": [check], "summary": {"pass": 1}, "gains": {"name": path}}, width=60)
    assert f"{path}: 1 checks" in text.replace("\n", " ")
    assert any(line.startswith(path) for line in text.splitlines())  # one piece, on a line of its own
