"""Walk the public API with bad input: every error is one of the library's classes, and its
message names the bad value.

Each case is (label, call, text the message must contain). A bare ValueError, TypeError,
IndexError or RecursionError from a public entry point fails here.
"""

import numpy as np
import pytest

import stlcontrol as sc
from stlcontrol.control.baselines import CBFOnlyController, RobustnessController
from stlcontrol.control.decomposition import CBFDesign, DecompositionController
from stlcontrol.control.program import ProgramConfig
from stlcontrol.dynamics import (
    custom_system,
    discrete_step,
    double_integrator,
    make_system,
    single_integrator,
    unicycle,
)
from stlcontrol.errors import ConfigError, STLError, STLTypeError
from stlcontrol.runner import build_controller
from stlcontrol.scenario import load_scenario
from stlcontrol.stl.ast import Always, And, Eventually, Predicate
from stlcontrol.stl.expr import Const, Var, as_expr, norm, signal

PHI = sc.parse("F[0, 1] (x >= 1)")
TRACE = {"x": np.linspace(0.0, 2.0, 21)}
SPEC = "F[0, 2] (x >= 1) & G[0, 2] (x <= 3)"


def _controller(cls, **kw):
    return cls(single_integrator(1), SPEC, **kw)


CASES = [
    # parsing
    ("parse syntax", lambda: sc.parse("F[0, 1] (x >= "), "line 1"),
    ("parse non-str", lambda: sc.parse(5), "5"),
    ("parse unknown signal", lambda: sc.parse("x >= 1", signals=["y"]), "x"),
    ("parse bad interval", lambda: sc.parse("F[3, 1] (x >= 1)"), "[3"),
    # formula and expression nodes
    ("F a > b", lambda: Eventually(signal("x") >= 0, 5, 1), "[5.0, 1.0]"),
    ("G negative", lambda: Always(signal("x") >= 0, -1, 1), "-1"),
    ("G nan", lambda: Always(signal("x") >= 0, 0, float("nan")), "nan"),
    ("And one operand", lambda: And((PHI,)), "two operands"),
    ("And non-formula", lambda: PHI & 3, "3"),
    ("vector predicate", lambda: Predicate(Var("x"), "<=", as_expr([1, 2])), "[1, 2]"),
    ("bad comparator", lambda: Predicate(Var("x"), "==", Const(1)), "'=='"),
    ("as_expr bool", lambda: as_expr(True), "True"),
    ("as_expr inf", lambda: as_expr(float("inf")), "inf"),
    ("norm of str", lambda: norm("x"), "'x'"),
    ("inside_ball radius", lambda: sc.inside_ball(["x", "y"], [0, 0], -1), "-1"),
    ("inside_box bounds", lambda: sc.inside_box(["x"], [2], [1]), "2"),
    ("inside_box text bound", lambda: sc.inside_box(["x"], ["lo"], [1]), "'lo'"),
    ("inside_ball text radius", lambda: sc.inside_ball(["x"], [0], "r"), "'r'"),
    ("outside_ball text center", lambda: sc.outside_ball(["x"], "c", 1), "'c'"),
    ("linear text coefficient", lambda: sc.linear({"x": "a"}, 1), "'a'"),
    ("linear text bound", lambda: sc.linear({"x": 1}, "b"), "'b'"),
    ("signal non-str", lambda: sc.signal(5), "5"),
    # semantics
    ("robustness dt=True", lambda: sc.robustness(PHI, TRACE, dt=True), "True"),
    ("robustness dt='0.1'", lambda: sc.robustness(PHI, TRACE, dt="0.1"), "'0.1'"),
    ("robustness dt=0", lambda: sc.robustness(PHI, TRACE, dt=0), "0"),
    ("robustness dt=nan", lambda: sc.robustness(PHI, TRACE, dt=float("nan")), "nan"),
    ("robustness not a multiple", lambda: sc.robustness(PHI, TRACE, dt=0.3), "dt=0.3"),
    ("robustness missing signal", lambda: sc.robustness(PHI, {"y": [1.0]}, dt=1), "'x'"),
    ("robustness ragged", lambda: sc.robustness(PHI, {"x": [1.0], "y": [1, 2]}, 1), "x: 1"),
    ("robustness empty", lambda: sc.robustness(PHI, {"x": []}, dt=1), "0 samples"),
    ("robustness NaN", lambda: sc.robustness(PHI, {"x": [1.0, np.nan]}, dt=1), "NaN"),
    ("robustness text formula", lambda: sc.robustness("x >= 1", TRACE, dt=1), "'x >= 1'"),
    ("robustness until", lambda: sc.robustness(PHI, TRACE, 0.1, until="rtamt"), "'rtamt'"),
    ("robustness 1-D array", lambda: sc.robustness(PHI, np.zeros(3), 1), "(3,)"),
    ("satisfied dt=True", lambda: sc.satisfied(PHI, TRACE, dt=True), "True"),
    ("satisfied dt='0.1'", lambda: sc.satisfied(PHI, TRACE, dt="0.1"), "'0.1'"),
    ("satisfied keyword", lambda: sc.satisfied(PHI, TRACE, 0.1, until_=1), "until_"),
    ("observable dt", lambda: sc.observable_robustness(PHI, TRACE, dt=-2), "-2"),
    ("smooth_min eta", lambda: sc.smooth_min([1, 2], eta=0), "0"),
    ("smooth_min text", lambda: sc.smooth_min("abc", eta=1), "'abc'"),
    # decomposition
    ("decompose nested choice",
     lambda: sc.decompose("F[0,1] (x >= 1) | (G[0,1] (x <= 0) & (F[0,2] (x >= 2) | G[0,1] x <= 1))"
                          ),
     "|"),
    ("decompose until", lambda: sc.decompose(PHI, until="rtamt"), "'rtamt'"),
    ("decompose nested", lambda: sc.decompose("F[0,5] F[0,1] (x >= 1)"), "F[0, 1]"),
    ("decompose non-formula", lambda: sc.decompose(5), "5"),
    # dynamics
    ("single_integrator n", lambda: single_integrator(0), "0"),
    ("single_integrator u_max", lambda: single_integrator(2, u_max=-1), "-1"),
    ("double_integrator dim", lambda: double_integrator(dim=7), "7"),
    ("unicycle v_max", lambda: unicycle(v_max=0), "0"),
    ("make_system kind", lambda: make_system("boat"), "'boat'"),
    ("make_system param", lambda: make_system("unicycle", n=3), "'n'"),
    ("custom_system names", lambda: custom_system("s", ["x"], ["u"], lambda x: [0],
                                                  lambda x: [[1]], -1, 1, aliases={"p": "q"}),
     "q"),
    ("discrete_step dt=True", lambda: discrete_step(single_integrator(1), True), "True"),
    ("discrete_step dt='0.1'", lambda: discrete_step(single_integrator(1), "0.1"), "'0.1'"),
    ("discrete_step method", lambda: discrete_step(single_integrator(1), 0.1, method="e"), "'e'"),
    # simulation (validated before the controller is touched)
    ("simulate system", lambda: sc.simulate("robot", None, [0], 1, 0.1), "'robot'"),
    ("simulate dt=True", lambda: sc.simulate(single_integrator(1), None, [0], 1, True), "True"),
    ("simulate dt='0.1'", lambda: sc.simulate(single_integrator(1), None, [0], 1, "0.1"),
     "'0.1'"),
    ("simulate dt=0", lambda: sc.simulate(single_integrator(1), None, [0], 1, 0), "dt"),
    ("simulate t_final", lambda: sc.simulate(single_integrator(1), None, [0], -3, 0.1), "-3"),
    ("simulate t_final multiple", lambda: sc.simulate(single_integrator(1), None, [0], 1.05,
                                                      0.1), "1.05"),
    ("simulate x0 size", lambda: sc.simulate(single_integrator(1), None, [0, 1], 1, 0.1),
     "2 entries"),
    ("simulate x0 nan", lambda: sc.simulate(single_integrator(1), None, [np.nan], 1, 0.1),
     "nan"),
    ("simulate x0 text", lambda: sc.simulate(single_integrator(1), None, ["a"], 1, 0.1), "'a'"),
    ("simulate until", lambda: sc.simulate(single_integrator(1), None, [0], 1, 0.1,
                                           until="x"), "'x'"),
    # controllers and their settings
    ("controller dt=0", lambda: _controller(DecompositionController, dt=0), "dt"),
    ("controller dt=True", lambda: _controller(DecompositionController, dt=True), "True"),
    ("controller dt='0.1'", lambda: _controller(DecompositionController, dt="0.1"), "'0.1'"),
    ("cbf_only dt", lambda: _controller(CBFOnlyController, dt=-1), "-1"),
    ("robustness ctrl dt", lambda: _controller(RobustnessController, dt=float("inf")), "inf"),
    ("controller spec", lambda: _controller(DecompositionController, dt=0.1, until="x"), "'x'"),
    ("controller spec type", lambda: DecompositionController(single_integrator(1), 5, 0.1),
     "5"),
    ("controller signals", lambda: DecompositionController(single_integrator(1),
                                                           "F[0,1] (q >= 1)", 0.1), "q"),
    ("ProgramConfig horizon", lambda: ProgramConfig(horizon=0), "0"),
    ("ProgramConfig cbf", lambda: ProgramConfig(cbf="zcbf"), "'zcbf'"),
    ("ProgramConfig K_v", lambda: ProgramConfig(K_v=-1.0), "-1.0"),
    ("ProgramConfig Q", lambda: ProgramConfig(Q=(0.0,)), "0.0"),
    ("ProgramConfig eta", lambda: ProgramConfig(eta1=0.0), "0.0"),
    ("ProgramConfig rate", lambda: ProgramConfig(dcbf_rate=2.0), "2.0"),
    ("CBFDesign margin", lambda: CBFDesign(margin=-1.0), "-1.0"),
    # scenarios
    ("load_scenario name", lambda: load_scenario("no_such_scenario"), "no_such_scenario"),
    ("load_scenario file", lambda: load_scenario("/nonexistent/x.toml"), "/nonexistent/x.toml"),
    ("build_controller method", lambda: build_controller(load_scenario("paper"), "nope"),
     "'nope'"),
]


@pytest.mark.parametrize("label, call, needle", CASES, ids=[c[0] for c in CASES])
def test_public_api_raises_library_errors_naming_the_value(label, call, needle):
    with pytest.raises((STLError, STLTypeError)) as info:
        call()
    assert needle in str(info.value), f"{label}: message does not name {needle!r}"


def test_controller_dt_is_checked_under_its_own_name():
    # dt=0 used to be reported as `step_dt`, a name the user never passed.
    with pytest.raises(ConfigError) as info:
        DecompositionController(single_integrator(1), SPEC, dt=0)
    assert "step_dt" not in str(info.value) and "dt" in str(info.value)


def test_library_errors_are_builtin_subclasses():
    # Callers who do not care about the details can catch the builtin.
    assert issubclass(STLError, ValueError) and issubclass(STLTypeError, TypeError)
    for name in dir(sc.errors):
        obj = getattr(sc.errors, name)
        if isinstance(obj, type) and issubclass(obj, Warning):
            assert issubclass(obj, UserWarning), name  # warnings: UserWarning, filterable
        elif isinstance(obj, type) and issubclass(obj, Exception):
            assert issubclass(obj, STLError | STLTypeError), name


def test_old_import_paths_of_moved_errors_still_work():
    from stlcontrol.errors import ExprError, FormulaError
    from stlcontrol.stl.ast import FormulaError as OldFormulaError
    from stlcontrol.stl.expr import ExprError as OldExprError

    assert OldFormulaError is FormulaError and OldExprError is ExprError
