"""Hypothesis properties over random length perturbations of both Jansen modes."""

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from linkwear import Settings, evaluate, load_mechanism

JANSEN = load_mechanism("jansen")
BASE = JANSEN.default_lengths()
SETTINGS = {m: Settings(angles=90, method=m) for m in ("fast", "dense")}
FAST = SETTINGS["fast"]
factors = st.lists(st.floats(-0.15, 0.15), min_size=BASE.size, max_size=BASE.size)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(factors=factors, mode=st.sampled_from(["paper", "strandbeest"]), method=st.sampled_from(["fast", "dense"]))
def test_outputs_finite_where_assembled_and_flagged_otherwise(factors, mode, method):
    lengths = BASE * (1 + np.array(factors))
    ev = evaluate(JANSEN, lengths, assembly=mode, settings=SETTINGS[method])
    if ev.assembles[0]:
        assert ev.margin[0] >= 0
        for name in (
            "pin_force",
            "crank_torque",
            "wear_mean",
            "wear_exact",
            "rotation",
            "duty",
            "step",
            "clearance",
            "flatness",
            "ripple",
        ):
            assert np.all(np.isfinite(getattr(ev, name))), name
        # cond(Φ_qᵀ) is the dense path's alone; the fast path leaves it NaN by design
        assert np.all(np.isfinite(ev.cond)) == (method == "dense")
        assert np.all(ev.wear_mean >= 0) and np.all(ev.wear_exact >= 0)
        assert ev.newton_euler_residual[0] < 1e-8
    else:
        assert ev.margin[0] < 0 and np.isfinite(ev.margin[0])
        failure = ev.failure(0)
        assert failure is not None and failure["angles_deg"]


@settings(max_examples=10, deadline=None)
@given(factors=st.lists(factors, min_size=2, max_size=6))
def test_batch_equals_one_by_one(factors):
    lengths = BASE * (1 + np.array(factors))
    batch = evaluate(JANSEN, lengths, assembly="paper", settings=FAST)
    for n in range(lengths.shape[0]):
        single = evaluate(JANSEN, lengths[n], assembly="paper", settings=FAST)
        assert single.assembles[0] == batch.assembles[n]
        assert np.allclose(single.wear_mean[0], batch.wear_mean[n], rtol=1e-12, equal_nan=True)
