"""The shipped writing model (``pretrained-model``): the project's real-handwriting recipe trained
and measured at a scale, packaged as the package ships it, and its bytes compared with the model
this installation ships (made by the reduced scale; docs/model-card.md)."""

from __future__ import annotations

from dmptools.evaluation.realwriting import benchmark_table
from dmptools.experiments.chapter2 import evaluate_step, judge_step
from dmptools.experiments.configs import Scale
from dmptools.experiments.realwriting import amnist_test_step, natural_eval_step, natural_refined_step, natural_run
from dmptools.experiments.runner import Step
from dmptools.experiments.sections import Section, pm

SHIPPED_SCALE = "reduced"  # the scale whose model the package ships


def pretrained_steps(sc: Scale, ctx: dict) -> list[Step]:
    data, train = natural_run(sc)
    return [data, train, *([judge_step()] if sc.legible else []),
            amnist_test_step(ctx), natural_eval_step(sc), natural_refined_step(sc),
            evaluate_step("eval-natural", train.name, f"@{data.name}/data.npz", sc),
            Step("package-model", "package-model", {"run": f"@{train.name}/run"}, cost=0.1)]


def pretrained_report(res: dict, sc: Scale, ctx: dict) -> Section:
    from dmptools.fileio import file_sha256
    from dmptools.training.pretrained import FILES, pretrained_path

    made = res["package-model"]["sha256"]
    try:
        shipped = {f: file_sha256(pretrained_path() / f) for f in FILES}
    except (OSError, ValueError):
        shipped = {}
    same = bool(shipped) and made == shipped
    synth = res["eval-natural"]
    real = {"network": res["eval-amnist-natural"], "refined on the ink": res["eval-amnist-natural-refined"]}
    o = synth["errors"]["overall"]
    leg = synth.get("legibility")
    lines = ["The network `dmptools eval predict` uses when no `--run` is given: CIMEDNet trained with the trajectory "
             "loss on the natural-handwriting family (one writing direction per look), the project's recipe for real "
             "handwriting. Packaged by the `package-model` step (`dmptools.training.pretrained.package_run`).", "",
             "| digits | n | DTW, px | legible |", "|---|---|---|---|",
             f"| generated (natural family, test split) | {o['n']} | {pm(o['mean'], o['std'])} | "
             + (f"{100 * leg['predicted']:.1f} %" if leg else "n/a") + " |", "",
             "Real handwriting (a-MNIST digits no model was trained or tuned on), the network's movement and the "
             "same refined on the ink (what `eval predict` writes by default):", "",
             *benchmark_table({k: e["real_handwriting"] for k, e in real.items()}, "movement"), "",
             "| file | made by this run (sha256) | shipped in this installation |", "|---|---|---|"]
    lines += [f"| {f} | `{made[f][:16]}` | `{shipped[f][:16]}` |" if shipped else f"| {f} | `{made[f][:16]}` | none |"
              for f in FILES]
    if sc.name != SHIPPED_SCALE:
        lines += ["", f"The package ships the {SHIPPED_SCALE} scale's model; this {sc.name} scale trains another."]
    return Section("\n".join(lines), same if sc.name == SHIPPED_SCALE else None,
                   "the shipped model is the one this command makes (the same bytes on the same machine kind)")
