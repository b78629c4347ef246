"""Warm starts of a cycle's frames: the better of the extrapolation and the last frame."""


import pytest

from meshrecon.fitting import FitOptions



def test_a_warm_frame_starts_from_the_better_of_the_extrapolation_and_the_last_frame(ed):
    from dataclasses import replace

    from meshrecon.cycle.warm import WARM_STAGES, candidate_starts, predicted_start, warm_state
    from meshrecon.fitting.fit import fit_setup, initial_state
    from meshrecon.fitting.terms import cavity_volume
    from meshrecon.ghd import GHDParams
    from meshrecon.lv.phantoms import sax_stack

    setup = fit_setup([sax_stack(ed, n_slices=5)], FitOptions(myo=2, cavity=1, rv=3, stages=WARM_STAGES,
                                                              shifts="none"))
    s0 = initial_state(setup)
    pose = s0["pose"]
    good = GHDParams(s0["modes"].phi.copy(), pose.q.copy(), pose.s, pose.t.copy())
    bad = replace(good, s=1.4 * good.s)  # a start 40 % too large
    history = [(bad, None), (good, None)]
    assert len(candidate_starts(history[:1])) == 1 and len(candidate_starts(history)) == 2
    assert candidate_starts(history)[1][0] is good and candidate_starts(history)[0][0].s == pytest.approx(predicted_start(history)[0].s)
    for candidates in ([(bad, None), (good, None)], [(good, None), (bad, None)]):
        st = warm_state(setup, candidates)
        assert st["pose"].s == pytest.approx(good.s)  # whatever the order
        V = st["pose"].forward(st["pose"].x0(), setup.pre.basis.V0 + setup.pre.basis.U @ st["modes"].phi)
        assert cavity_volume(V, setup.template)[0] > 0
