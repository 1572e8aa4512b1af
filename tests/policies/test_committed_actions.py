"""Every committed checkpoint acts as it did when the reference was written (tests/policies/committed_actions.py,
at the commit the reference records, before the policy code moved into its families): the same robosuite actions
for the first control steps of one fixed Lift episode, through the evaluation's own controller."""

import json

import numpy as np
import pytest

from tests.policies.committed_actions import REFERENCE, ROOT, committed_checkpoints, first_actions

SAVED = json.loads(REFERENCE.read_text())


def test_the_reference_covers_every_committed_checkpoint():
    assert sorted(SAVED["actions"]) == [str(p.relative_to(ROOT)) for p in committed_checkpoints()]


@pytest.mark.parametrize("name", sorted(SAVED["actions"]))
def test_a_committed_checkpoint_gives_the_actions_it_gave_before_the_move(name):
    actions = np.array(first_actions(ROOT / name))
    # Deterministic on one machine; across CPUs the float kernels differ (an AMD EPYC with AVX-512 gave up to 9e-5
    # from the reference's machine, repeat for repeat the same), so the tolerance is 5e-4 of an action in [-1, 1]:
    # well under what a changed frame, normalisation or controller does to them.
    np.testing.assert_allclose(actions, np.array(SAVED["actions"][name]), rtol=0, atol=5e-4, err_msg=name)
