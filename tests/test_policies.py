"""Named policies: the shipped per-family tuned gains."""


def test_the_family_tuned_gains_are_the_family_tuner_results_shipped():
    """family-tuned:FAMILY is a copy of the tuner's result for that family, byte for byte, and
    runs as a fixed policy centred on those gains; an unknown family names the allowed ones."""
    import json
    import os

    import pytest

    from baselines.policies import family_tuned_path, make_policy
    from contour_gym.envs.families import FAMILIES

    root = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
    for family in FAMILIES:
        with open(family_tuned_path(family), "rb") as fh, \
                open(os.path.join(root, "benchmarks", "results", "tuned_family", family, "tuned_gains.json"), "rb") as gh:
            assert fh.read() == gh.read(), family
        named = make_policy(f"family-tuned:{family}")
        with open(family_tuned_path(family)) as fh:
            assert named.controller == json.load(fh)["gains"]
    with pytest.raises(ValueError, match="machining"):
        make_policy("family-tuned:milling")
