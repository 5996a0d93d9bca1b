"""solvers.continuation.natural_parameter on a toy problem whose answer is known at every load."""
from dataclasses import dataclass

from solvers.continuation import StepRules, natural_parameter


@dataclass
class _Result:
    converged: bool
    iterations: int = 1
    reason_name: str = "diverged"


class TwoBranches:
    """x(t) on one of two branches, x = t (branch 0) or x = −t (branch 1); a solve keeps the branch of its
    initial guess (the state the predictor restored) and fails at the loads in ``fail_at`` once each."""

    def __init__(self, fail_at=()):
        self.x, self.fail_at = 0.0, set(fail_at)
        self.predicted_from = []          # per predict: the loads and states of the history it was given

    def branch(self) -> int:
        return 1 if self.x < 0 else 0

    def save(self):
        return self.x

    def restore(self, snapshot):
        self.x = snapshot

    def predict(self, t_new, history):
        self.predicted_from.append(list(history))
        self.restore(history[-1][1])

    def solve_at(self, t):
        if t in self.fail_at:
            self.fail_at.discard(t)
            self.x = float("nan")             # a failed solve leaves garbage behind
            return _Result(False)
        self.x = -t if self.branch() else t
        return _Result(True)


def test_a_state_moved_by_after_step_is_the_one_the_path_goes_on_from():
    """after_step moves the state at t = 2 to the other branch (x = −2): the next steps start from it
    (x = −t from then on), the predictor's history holds only that state (no secant across the two branches),
    and a failed step restores it, not the state the solve had found before the move."""
    problem = TwoBranches(fail_at={3.0})

    def switch(step) -> bool:
        if step.load == 2.0:
            problem.x = -problem.x
            return True
        return False

    steps = [(step.load, problem.x) for step in natural_parameter(problem, 0.0, 5.0, StepRules(1.0, 0.1, 1.0),
                                                                   after_step=switch)]
    assert steps[:3] == [(1.0, 1.0), (2.0, -2.0), (2.5, -2.5)]
    assert steps[-1] == (5.0, -5.0) and all(x == -t for t, x in steps[1:])
    # the step from 2 to 3 (failed) and its retry to 2.5 both predicted from the moved state alone
    assert problem.predicted_from[2] == [(2.0, -2.0)]
    assert problem.predicted_from[3] == [(2.0, -2.0)]
    assert problem.predicted_from[4] == [(2.0, -2.0), (2.5, -2.5)]


def test_without_after_step_the_history_keeps_the_last_two_states():
    problem = TwoBranches()
    loads = [step.load for step in natural_parameter(problem, 0.0, 3.0, StepRules(1.0, 0.1, 1.0))]
    assert loads == [1.0, 2.0, 3.0]
    assert problem.predicted_from[-1] == [(1.0, 1.0), (2.0, 2.0)]


class LinearCritical:
    """x = t on a path whose test function θ(t) = t − 0.7 is positive (stable) above t = 0.7; a solve at a
    load in ``fail_at`` does not converge."""

    def __init__(self, fail_at=()):
        self.x, self.load, self.fail_at, self.solved = 0.0, 0.0, set(fail_at), []

    def save(self):
        return (self.x, self.load)

    def restore(self, snapshot):
        self.x, self.load = snapshot

    def predict(self, t_new, history):
        self.restore(history[-1][1])

    def solve_at(self, t):
        self.solved.append(t)
        if t in self.fail_at:
            return _Result(False)
        self.x, self.load = t, t
        return _Result(True)

    def probe(self):
        from solvers.critical import Probe

        theta = self.x - 0.7
        return Probe(theta > 0, theta, {"twice_x": 2 * self.x}, {"n": 2})


def test_locate_critical_finds_the_zero_of_a_linear_test_function():
    """A linear θ: the secant across any bracket is exact, 0.7, and the record is interpolated to it; four
    halvings of [0.5, 1.0] leave the bracket [0.6875, 0.71875]; the problem ends at the unstable end given."""
    from solvers.critical import locate_critical

    problem = LinearCritical()
    found = locate_critical(problem, (1.0, (1.0, 1.0)), (0.5, (0.5, 0.5)), problem.probe, halvings=4)
    assert problem.solved == [0.75, 0.625, 0.6875, 0.71875]
    assert (found.unstable_load, found.stable_load) == (0.6875, 0.71875)
    assert found.estimate == "secant of θ"
    assert abs(found.load - 0.7) < 1e-12 and abs(found.record["twice_x"] - 1.4) < 1e-12
    assert found.unstable_end.mode == {"n": 2} and found.failed_solves == 0
    assert problem.save() == (0.5, 0.5)


def test_locate_critical_keeps_the_bracket_when_a_midpoint_fails():
    from solvers.critical import locate_critical

    problem = LinearCritical(fail_at={0.625})
    found = locate_critical(problem, (1.0, (1.0, 1.0)), (0.5, (0.5, 0.5)), problem.probe, halvings=4)
    assert problem.solved == [0.75, 0.625]
    assert (found.unstable_load, found.stable_load) == (0.5, 0.75) and found.failed_solves == 1
    assert abs(found.load - 0.7) < 1e-12


def test_locate_critical_refuses_ends_of_the_same_verdict():
    import pytest

    from solvers.critical import locate_critical

    problem = LinearCritical()
    with pytest.raises(ValueError, match="a stable and an unstable end"):
        locate_critical(problem, (1.0, (1.0, 1.0)), (0.8, (0.8, 0.8)), problem.probe)


def test_remeshing_path_hands_the_hook_the_index_across_remeshes(monkeypatch):
    """RemeshingPath.steps passes after_step on with the step's index counted across remeshes (the index the
    caller's rows carry), not natural_parameter's, which starts again on each new mesh."""
    from solvers import remesh

    class Toy(TwoBranches):
        num_dofs = 1

    monkeypatch.setattr(remesh, "settle", lambda new, load, **_: new.solve_at(load))
    seen = []

    def hook(step):
        seen.append(step.index)
        return False

    path = remesh.RemeshingPath(Toy(), lambda old: Toy(), lambda model: len(seen) == 2)
    indices = [step.index for step in path.steps(0.0, 4.0, StepRules(1.0, 0.1, 1.0), after_step=hook)]
    assert len(path.remeshes) == 1
    assert indices == seen == [1, 2, 3, 4]


def test_remeshing_path_does_not_remesh_after_the_last_step(monkeypatch):
    """A mesh that wants a remesh after every step is remeshed after each step but the last: the run is
    over there, and a remesh that failed at the end (the buckled cap: benchmarks/neck3d_cap.md) would fail
    a finished run."""
    from solvers import remesh

    class Toy(TwoBranches):
        num_dofs = 1

    monkeypatch.setattr(remesh, "settle", lambda new, load, **_: new.solve_at(load))
    path = remesh.RemeshingPath(Toy(), lambda old: Toy(), lambda model: True)
    loads = [step.load for step in path.steps(0.0, 3.0, StepRules(1.0, 0.1, 1.0))]
    assert loads == [1.0, 2.0, 3.0]
    assert [info["load"] for info in path.remeshes] == [1.0, 2.0]


def test_remeshing_path_passes_easy_iterations_on(monkeypatch):
    """A step grows (× 1.5) only after a solve of at most ``easy_iterations`` iterations, and RemeshingPath
    passes the bound on to natural_parameter (the ALE cap's solves take 6: at the default 4 its steps stay
    at their first size). Solves of 6 iterations: steps 0.5, 0.5, … at 4; 0.5, 0.75, 1.0 (max) at 8."""
    from solvers import remesh

    class Slow(TwoBranches):
        num_dofs = 1

        def solve_at(self, t):
            result = super().solve_at(t)
            return _Result(result.converged, iterations=6)

    monkeypatch.setattr(remesh, "settle", lambda new, load, **_: new.solve_at(load))
    sizes = {}
    for easy in (4, 8):
        path = remesh.RemeshingPath(Slow(), lambda old: Slow(), lambda model: False)
        sizes[easy] = [round(step.step_size, 12) for step in path.steps(0.0, 3.0, StepRules(0.5, 0.1, 1.0),
                                                                          easy_iterations=easy)]
    assert sizes[4] == [0.5] * 6
    assert sizes[8] == [0.5, 0.75, 1.0, 0.75]       # the last step ends exactly at 3


def test_remeshing_path_goes_on_on_the_old_mesh_when_a_quality_remesh_fails(monkeypatch):
    """A new mesh made for the element quality that does not converge is dropped: the path goes on on the
    old model (every step converged there) and tries again ``retry_steps`` steps later; the attempt is in
    ``failed_remeshes``. One made after failed steps that does not converge stops the path."""
    import pytest

    from solvers import remesh
    from solvers.continuation import ContinuationError

    class Toy(TwoBranches):
        num_dofs = 1

    built = []

    def new_mesh(old):
        built.append(Toy())
        return built[-1]

    # the first two new meshes do not converge, the third does
    monkeypatch.setattr(remesh, "settle", lambda new, load, **_: _Result(len(built) > 2))
    first = Toy()
    path = remesh.RemeshingPath(first, new_mesh, lambda model: True, retry_steps=2)
    loads = [step.load for step in path.steps(0.0, 6.0, StepRules(1.0, 0.1, 1.0))]
    assert loads == [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    assert [f["load"] for f in path.failed_remeshes] == [1.0, 3.0]      # retried two steps after each
    assert [info["load"] for info in path.remeshes] == [5.0]
    assert path.model is built[2] and first.x == 5.0                    # the old model went on to 5

    # after failed steps: no retry, the path stops with the reason
    monkeypatch.setattr(remesh, "settle", lambda new, load, **_: _Result(False))
    path = remesh.RemeshingPath(Toy(fail_at={2.0, 1.5, 1.25, 1.125}), new_mesh, lambda model: False)
    with pytest.raises(ContinuationError, match="failed steps.*did not converge"):
        list(path.steps(0.0, 3.0, StepRules(1.0, 0.1, 1.0, max_failures=4)))
    assert [f["why"] for f in path.failed_remeshes] == ["failed steps"]
