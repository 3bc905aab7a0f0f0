"""The buffered call gives what an ordinary CasADi call gives, and keeps no result aliased."""

import casadi as ca
import numpy as np

from udmc_sumo.control.buffered_call import BufferedCall


def _qp() -> ca.Function:
    x, p = ca.SX.sym("x", 3), ca.SX.sym("p", 2)
    nlp = {"x": x, "p": p, "f": ca.sumsqr(x - ca.vertcat(p, 1.0)),
           "g": ca.vertcat(x[0] + x[1], x[2])}
    return ca.nlpsol("qp", "ipopt", nlp, {"print_time": False, "ipopt": {"print_level": 0}})


def test_a_solver_gives_the_ordinary_calls_solution_and_statistics() -> None:
    solver = _qp()
    args = {"x0": np.zeros(3), "p": np.array([2.0, 3.0]), "lbg": np.array([-np.inf, 0.0]),
            "ubg": np.array([4.0, 0.5])}
    plain = solver(**args)
    call = BufferedCall(solver)
    out = call(**args)
    for name in ("x", "f", "g", "lam_g"):
        np.testing.assert_array_equal(out[name], np.asarray(plain[name]).ravel())
    assert call.stats()["return_status"] == solver.stats()["return_status"] == "Solve_Succeeded"
    # x0 + x1 <= 4 holds the unconstrained optimum (2, 3) back; x2 <= 0.5 holds 1 back.
    np.testing.assert_allclose(out["x"], [1.5, 2.5, 0.5], atol=1e-6)


def test_inputs_left_out_take_the_functions_defaults() -> None:
    solver = _qp()
    call = BufferedCall(solver)
    call(x0=np.ones(3), p=np.zeros(2), lbx=np.full(3, 5.0), ubx=np.full(3, 6.0))
    out = call(x0=np.zeros(3), p=np.array([2.0, 3.0]))  # no bounds: the defaults (none)
    np.testing.assert_allclose(out["x"], [2.0, 3.0, 1.0], atol=1e-6)


def test_positional_arguments_and_results_that_a_later_call_does_not_overwrite() -> None:
    x, p = ca.SX.sym("x", 2), ca.SX.sym("p")
    f = ca.Function("f", [x, p], [x * p, ca.sum1(x)])
    call = BufferedCall(f)
    first = call(np.array([1.0, 2.0]), 3.0)
    second = call(np.array([5.0, 7.0]), 2.0)
    np.testing.assert_array_equal(first["o0"], [3.0, 6.0])
    np.testing.assert_array_equal(first["o1"], [3.0])
    np.testing.assert_array_equal(second["o0"], [10.0, 14.0])


def test_a_function_with_a_sparse_input_is_called_the_ordinary_way() -> None:
    x = ca.SX.sym("x", ca.Sparsity.diag(2))
    f = ca.Function("f", [x], [ca.sum1(ca.sum2(x))])
    out = BufferedCall(f)(ca.DM(ca.Sparsity.diag(2), [1.0, 4.0]))
    np.testing.assert_array_equal(out["o0"], [5.0])


def test_each_function_gets_one_call_and_a_lazy_one_is_read_on_first_use(tmp_path) -> None:
    from udmc_sumo.control.buffered_call import BufferedCalls
    from udmc_sumo.control.solver_cache import LazyFunction

    x = ca.SX.sym("x")
    f = ca.Function("f", [x], [2 * x])
    f.save(str(tmp_path / "f.casadi"))
    lazy = LazyFunction(tmp_path / "f.casadi", fallback=lambda: f)
    calls = BufferedCalls()
    assert calls(f) is calls(f)
    np.testing.assert_array_equal(calls(lazy)(3.0)["o0"], [6.0])
    assert calls(lazy) is calls(lazy) and calls(lazy) is not calls(f)
