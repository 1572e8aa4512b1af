"""`reports`: the paper's Tab. 1/2/3 and the plots, from the results file, under `<storage>/reports/`."""

import dagster as dg

from assets.lib import png_markdown
from assets.resources import ResultsDB, Storage

GROUP = "results"


@dg.asset(
    group_name=GROUP,
    code_version="1",
    kinds={"markdown"},
    deps=["results_db"],
    automation_condition=dg.AutomationCondition.eager(),  # in the same run as results_db
)
def reports(context: dg.AssetExecutionContext, storage: Storage, results: ResultsDB) -> dg.MaterializeResult:
    """Tab. 1 (official, cross-embodiment), Tab. 2 (mutated camera and layout), Tab. 3 (real robot) as Markdown,
    and three plots: success vs condition, success per task and robot, the training-loss overlay."""
    from dexbev.results import has_view, query
    from dexbev.results.reports import read_losses, read_samples_per_step, write_reports

    trained = has_view(results.path, "training")
    _, rows = query(results.path, "SELECT DISTINCT experiment FROM training") if trained else ([], [])
    experiments = sorted(r[0] for r in rows)
    losses = read_losses(storage.path / "training", experiments)
    per_step = read_samples_per_step(storage.path / "training", experiments)
    out = write_reports(results.path, storage.path / "reports", losses, per_step)
    images = {k: png_markdown(p, k.replace("_", " ")) for k, p in out.files.items() if p.suffix == ".png"}
    tables = {k: dg.MetadataValue.md(out.files[k].read_text()) for k in ("tab1", "tab2", "tab3")}
    numbers = {f"success_pct.{e}.{c}": dg.MetadataValue.float(v) for (e, c), v in out.mean_success.items()}
    numbers |= {f"final_loss.{e}": dg.MetadataValue.float(v) for e, v in out.final_loss.items()}
    context.log.info("reports: " + ", ".join(str(p) for p in out.files.values()))
    return dg.MaterializeResult(
        metadata={
            "folder": dg.MetadataValue.path(str(storage.path / "reports")),
            "files": dg.MetadataValue.json({k: str(p) for k, p in out.files.items()}),
            **tables,
            **images,
            **numbers,
        }
    )
