"""scripts/cv_coherence.py's leave-one-scene-out selection."""
import numpy as np

from tests.conftest import load_script


def test_each_held_out_scene_gets_the_best_point_on_the_others_and_ties_are_averaged():
    cv = load_script("cv_coherence")
    # F1[grid point, threshold, scene]; point 2 is the default
    F = np.array([[[0.9, 0.9, 0.5]],
                  [[0.8, 0.8, 0.9]],
                  [[0.9, 0.9, 0.7]]])
    per_t, joint, st_t, st_j = cv.loso(F, 2)
    # scenes 0 and 1 held out: point 1 is best on the rest (0.85); scene 2 held out: points 0 and 2 tie (0.9)
    np.testing.assert_allclose(per_t, [[0.8, 0.8, 0.6]])
    np.testing.assert_allclose(joint, per_t)                   # one threshold: the same choice
    assert st_t.tolist() == [[1, 0]] and st_j.tolist() == [1, 0]   # the default among the best once, never alone
