"""A results file's targets (``conf/targets/*.yaml``) checked against ``sim_success``: met, missed or pending."""

from __future__ import annotations

import functools
from pathlib import Path

from dexbev.paths import conf_dir


def load_targets(path: str | Path) -> dict:
    """A targets file as ``check_targets`` reads it. Its ``cells`` may name an evaluation config (``eval/suite``):
    the cells are then that config's ``tasks`` (task -> robot -> dataset), the suite's one map."""
    from omegaconf import OmegaConf

    spec = OmegaConf.to_container(OmegaConf.load(path), resolve=True)
    if isinstance(spec.get("cells"), str):
        source = conf_dir() / f"{spec['cells']}.yaml"
        if not source.is_file():
            raise ValueError(f"{path}: cells names {spec['cells']!r}, but {source} does not exist")
        spec["cells"] = {str(t): list(robots) for t, robots in OmegaConf.load(source).tasks.items()}
    return spec


def check_targets(db_file: str | Path, spec: dict) -> list[dict]:
    """Each target of ``spec`` (``conf/targets/*.yaml``) checked against ``sim_success``: one dict per target with
    ``status`` (met / missed / pending), the cells that met it, and the worst cell's values.

    ``spec``: ``episodes`` (a complete cell's count), ``cells`` (task -> robots) and ``targets``, each with a
    ``name``, a ``model`` experiment and a ``condition``, and either ``rivals`` with ``lead_points`` (in every cell,
    the model's success minus the best rival's is at least that) or ``mean_pct`` (the model's success averaged over
    the cells is at least that). A cell whose episodes are not all in is pending: a lead target is missed as soon as
    the model's complete cell is short of the lead over one rival whose cell is complete (the best rival can only be
    better), and met once every rival's cell is in; a mean target is checked once every cell is in.
    """
    import duckdb

    with duckdb.connect(str(db_file), read_only=True) as con:
        got = {
            (e, t, r, c): (n, pct)
            for e, t, r, c, n, pct in con.execute(
                "SELECT experiment, task, robot, condition, episodes, success_pct FROM sim_success"
            ).fetchall()
        }
    episodes = int(spec["episodes"])
    cells = [(str(t), str(r)) for t, robots in spec["cells"].items() for r in robots]

    def complete(exp, task, robot, condition):  # success % of a complete cell, else None
        n, pct = got.get((exp, task, robot, condition), (0, None))
        return pct if n >= episodes else None

    out = []
    for target in spec["targets"]:
        model, condition = str(target["model"]), str(target["condition"])
        cell = functools.partial(complete, condition=condition)
        row = {"target": str(target["name"]), "model": model, "condition": condition}
        if ("mean_pct" in target) == ("rivals" in target and "lead_points" in target):
            raise ValueError(f"target {target['name']!r}: give either mean_pct, or rivals and lead_points")
        if "mean_pct" in target:
            values = [cell(model, t, r) for t, r in cells]
            done = [v for v in values if v is not None]
            mean = sum(done) / len(done) if done else None
            row.update(required=f"mean >= {target['mean_pct']}%", cells=f"{len(done)}/{len(cells)} in")
            row["value"] = "–" if mean is None else f"mean {mean:.1f}%" + ("" if len(done) == len(cells) else " so far")
            row["status"] = (
                "pending" if len(done) < len(cells) else "met" if mean >= float(target["mean_pct"]) else "missed"
            )
        else:
            rivals, need = [str(x) for x in target["rivals"]], float(target["lead_points"])
            leads, met, missed, ahead, rivals_in = [], 0, 0, 0, set()
            for t, r in cells:
                mine = cell(model, t, r)
                theirs = [(v, x) for v, x in ((cell(x, t, r), x) for x in rivals) if v is not None]
                if mine is None or not theirs:
                    continue
                best, who = max(theirs)
                leads.append((mine - best, f"{t}/{r}: {mine:.0f}% vs {who} {best:.0f}%"))
                # Behind one rival already is behind the best; ahead of all needs all of them in.
                missed += mine - best < need
                met += mine - best >= need and len(theirs) == len(rivals)
                ahead += mine - best >= need
                rivals_in |= {x for _, x in theirs}
            worst = min(leads) if leads else None
            # While rivals are missing, say how the cells stand against those in so far.
            partial = 0 < len(rivals_in) < len(rivals) and not missed
            so_far = f" ({ahead} ahead of the {len(rivals_in)} of {len(rivals)} rivals in)" if partial else ""
            row.update(required=f"lead >= {need:g} points in every cell", cells=f"{met}/{len(cells)} met{so_far}")
            row["value"] = "–" if worst is None else f"worst {worst[1]} ({worst[0]:+.0f})"
            row["status"] = "missed" if missed else "met" if met == len(cells) else "pending"
        out.append(row)
    return out
