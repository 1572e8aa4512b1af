"""No demo is evaluated on and no reported number is tuned on: every sim dataset's demo seeds are a block of its
own, computed from its task, robot, condition and size, apart from every other dataset's and from the evaluation and
tuning seeds (dexbev/protocol/seeds.py)."""

from itertools import combinations

from dexbev.config import dataset_names, experiment_names, load_config, load_experiment_config
from dexbev.data.checks import load_dataset_config
from dexbev.protocol import EVALUATION, TUNING, demo_seed, demo_seeds
from dexbev.protocol.seeds import DEMO_BLOCK, DEMO_START, HELD_OUT


def _generated() -> dict[str, tuple[tuple, range]]:
    """Each dataset that generates demos: what it generates, and every seed it may use."""
    attempts = int(load_config("generate").max_attempts_per_episode)
    out = {}
    for name in dataset_names():
        cfg = load_dataset_config(name)
        source = cfg.source
        if source.type != "sim" or source.get("demos_of"):
            continue
        what = (source.task, cfg.robot.name, source.condition, int(source.n_episodes), tuple(source.image_size))
        out[name] = (what, demo_seeds(source.seed, source.n_episodes, attempts))
    return out


def test_the_seed_ranges_are_apart():
    assert EVALUATION.stop <= TUNING.start and TUNING.stop <= HELD_OUT.start and HELD_OUT.stop <= DEMO_START


def test_every_dataset_has_its_own_block_of_demo_seeds():
    generated = _generated()
    assert len(generated) >= 9
    for name, ((task, robot, condition, n, _), seeds) in generated.items():
        assert seeds.start == demo_seed(task, robot, condition, n), name
        assert seeds.start >= DEMO_START and len(seeds) <= DEMO_BLOCK, name
    for (a, (what_a, seeds_a)), (b, (what_b, seeds_b)) in combinations(generated.items(), 2):
        if what_a == what_b:  # the same demos under two names (e.g. one processed two ways)
            assert seeds_a == seeds_b
            continue
        assert not set(seeds_a) & set(seeds_b), f"{a} and {b} share demo seeds"


def test_evaluations_use_evaluation_or_tuning_seeds_only():
    reported = {name: load_experiment_config(name).eval for name in experiment_names()}
    archived = {
        name: load_experiment_config(name).eval for name in set(experiment_names(archived=True)) - set(reported)
    }
    for name, ev in reported.items():
        seeds = range(int(ev.seed), int(ev.seed) + int(ev.episodes))
        assert seeds.start in EVALUATION and seeds.stop <= EVALUATION.stop, name
    for name, ev in archived.items():  # a probe may report tuning episodes only
        seeds = range(int(ev.seed), int(ev.seed) + int(ev.episodes))
        assert any(seeds.start in r and seeds.stop <= r.stop for r in (EVALUATION, TUNING)), name


def test_a_new_dataset_moves_no_other_datasets_seeds():
    before = demo_seed("stack", "panda", "camera+layout+mount", 100)
    assert demo_seed("stack", "kinova3", "camera+layout+mount", 100) != before
    assert demo_seed("stack", "panda", "camera+layout+mount", 100) == before
