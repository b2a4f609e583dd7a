"""graspkit train: train the learned models on graspkit's own datasets (``train grasp``: the grasp samplers; ``train ranker``: the
samplers' hold ranker; ``train deform``: the learned deformation)."""

from __future__ import annotations

import shlex
import time
from dataclasses import asdict
from pathlib import Path
from typing import Annotated, Optional

import typer

from graspkit.cli import _common as c
from graspkit.cli._console import err_console, usage_error
from graspkit.cli._groups import FlagGroup

app = typer.Typer(cls=FlagGroup, add_completion=False, help="Train the learned models on graspkit's datasets (seeded, resumable: rerun the same command to resume).",
                  no_args_is_help=True, context_settings={"help_option_names": ["-h", "--help"]})
DEVICE_HELP = ("cpu, cuda or cuda:N (a CUDA build of torch and a GPU). The data are drawn on the CPU either way; only a CPU "
               "run is bitwise reproducible, and a run may resume on another device.")
GraspKind = c.choices("GraspKind", ("dvqvae2", "dvqvae", "cvae"))
DeformKind = c.choices("DeformKind", ("uformer", "pointnet"))
PositionEncoding = c.choices("PositionEncoding", ("normal", "xyz"))
ContactKind = c.choices("ContactKind", ("paper", "object-to-hand"))


@app.command("grasp")
def grasp(
    model: Annotated[GraspKind, typer.Option("--model", help="dvqvae2 (Mesh UFormer object encoders), dvqvae (PointNet) or cvae (GraspCVAE).", case_sensitive=False)] = GraspKind.dvqvae2,
    data: Annotated[Path, typer.Option("--data", help="A graspkit synth-dataset folder.")] = Path("data/grasps"),
    out: Annotated[Optional[Path], typer.Option("--out", "-o", help="Run folder (checkpoint.pt, log.csv, model.safetensors, model.card.json); default graspkit-out/train/MODEL.")] = None,
    epochs: Annotated[int, typer.Option("--epochs", help="Epochs of the VQ-VAE / CVAE (each training grasp once per epoch).", min=1)] = 14,
    prior_epochs: Annotated[int, typer.Option("--prior-epochs", help="Epochs of the PixelCNN prior (DVQ-VAE).", min=0)] = 40,
    batch: Annotated[int, typer.Option("--batch", help="Grasps per batch.", min=1)] = 64,
    lr: Annotated[float, typer.Option("--lr", help="Adam learning rate (cosine decay to 1 %).")] = 1e-3,
    seed: Annotated[int, typer.Option("--seed")] = 0,
    threads: Annotated[int, typer.Option("--threads", help="Torch threads (0: torch's default).", min=0)] = 0,
    max_objects: Annotated[Optional[int], typer.Option("--max-objects", help="Use only the first N objects with grasps (quick runs, tests).", min=1)] = None,
    workers: Annotated[int, typer.Option("--workers", help="Processes rebuilding the objects the first time (cached after).", min=1)] = 2,
    device: Annotated[str, typer.Option("--device", help=DEVICE_HELP)] = "cpu",
    ship: Annotated[Optional[str], typer.Option("--ship", help="Also copy the weights and card to graspkit/assets/models/NAME.safetensors.")] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q")] = False,
) -> None:
    """Train a grasp sampler on a grasp dataset, split by object (validation objects are never trained on); writes the
    weights (safetensors) and a model card. Load them with graspkit sample --model RUN/model.safetensors."""
    model = c.value(model)
    if not data.is_dir():
        raise usage_error(f"--data {data}: no such folder; make one with graspkit synth-dataset {data}")
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    from graspkit.errors import GraspkitError
    from graspkit.grasp.learned.data import load_grasp_data
    from graspkit.grasp.learned.models import FORMAT, GraspModelConfig
    from graspkit.grasp.learned.train import TrainConfig, check_device, train_grasp
    from graspkit.nn.weights import models_dir, save_weights

    try:
        dev = check_device(device)
    except GraspkitError as exc:
        raise usage_error(str(exc)) from exc
    out = out or Path("graspkit-out") / "train" / model
    # the command that reproduces this run (every option that changes the result, spelled out; torch's sums depend on its
    # thread count)
    command = shlex.join(["graspkit", "train", "grasp", "--model", model, "--data", str(data), "--epochs", str(epochs), "--prior-epochs",
                          str(prior_epochs), "--batch", str(batch), "--lr", str(lr), "--seed", str(seed)]
                         + (["--max-objects", str(max_objects)] if max_objects else []) + (["--threads", str(threads)] if threads else [])
                         + (["--device", device] if dev.type != "cpu" else []))
    cfg = TrainConfig(model=GraspModelConfig(kind=model), epochs=epochs, prior_epochs=prior_epochs if model != "cvae" else 0, batch=batch, lr=lr,
                      seed=seed, threads=threads)
    try:
        ds = load_grasp_data(data, workers=workers, max_objects=max_objects)
        with Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed}/{task.total}"), TimeRemainingColumn(),
                      TextColumn("{task.fields[terms]}"), console=err_console, disable=quiet) as progress:
            tasks: dict = {}

            def report(stage, done, total, terms):
                if stage not in tasks:
                    tasks[stage] = progress.add_task(stage, total=total, terms="")
                shown = " ".join(f"{k} {v:.3g}" for k, v in terms.items() if k in ("loss", "vertex", "contact", "penetration", "vq", "kl", "prior_ce"))
                progress.update(tasks[stage], completed=done, terms=shown)

            state = train_grasp(ds, cfg, out, progress=report, device=dev)
    except GraspkitError as exc:
        err_console.print(f"[bold red]error:[/] {exc}")
        raise typer.Exit(1) from exc

    from graspkit.grasp.learned.models import build_model
    from graspkit.grasp.learned.train import grasp_model_card
    from graspkit.nn.training import plain_config, trained_model

    net, config = trained_model(out, build_model(cfg.model)), plain_config(cfg)
    card = grasp_model_card(net, cfg, ds, data, state, command, dev)
    path = save_weights(net, config, out / "model.safetensors", card, format=FORMAT)
    if ship:
        save_weights(net, card["config"], models_dir() / f"{ship}.safetensors", card, format=FORMAT)
    if not quiet:
        v = card["validation"]["final"] or {}
        err_console.print(f"{path}: {card['parameters']:,} parameters, {card['training_seconds']:.0f} s, validation loss {v.get('loss', float('nan')):.3f}")
    raise typer.Exit(0)


def _wide(recipes: list[dict], taken: list[dict], n: int, spaced: bool) -> list[dict]:
    """``n`` of the wide recipes (those with a ``minor_m``) not in ``taken``: evenly spaced, or the first n."""
    wide = [r for r in recipes if "minor_m" in r and r not in taken]
    if not spaced or n >= len(wide):
        return wide[:n]
    return [wide[round(i * (len(wide) - 1) / max(1, n - 1))] for i in range(n)]


@app.command("ranker")
def ranker(
    data: Annotated[Path, typer.Option("--data", help="A graspkit synth-dataset folder: its training-split objects are labelled, its validation split measures.")] = Path("data/grasps"),
    out: Annotated[Optional[Path], typer.Option("--out", "-o", help="Run folder (draws/, val/, model.safetensors, model.card.json); default graspkit-out/train/hold_ranker.")] = None,
    sampler: Annotated[str, typer.Option("--sampler", help="The learned sampler whose draws are labelled (a shipped name or .safetensors).")] = "dvqvae2",
    objects: Annotated[int, typer.Option("--objects", help="Training-split objects labelled, evenly spaced over the dataset.", min=1)] = 320,
    val_objects: Annotated[int, typer.Option("--val-objects", help="Validation-split objects labelled to measure the ranker (the first N).", min=1)] = 60,
    wide_objects: Annotated[int, typer.Option("--wide-objects", help="Wide training-split objects (8-12 cm thinnest side) labelled as well, evenly spaced.", min=0)] = 0,
    val_wide_objects: Annotated[int, typer.Option("--val-wide-objects", help="Wide validation-split objects labelled as well (the first N).", min=0)] = 0,
    draws: Annotated[int, typer.Option("--draws", help="Learned draws per object, each closed and put through the strict test.", min=2)] = 16,
    gtta_dirs: Annotated[int, typer.Option("--gtta-dirs", help="Random gravity directions per draw of a gtta displacement label, for heads that predict it (0: none; measured: they did not lower the displacement, README).", min=0)] = 0,
    thumb_open_deg: Annotated[Optional[float], typer.Option("--thumb-open-deg", help="The refinement's thumb swing of the labelled draws, degrees (default: the sampler's, SampleConfig.refine_thumb_open_deg).")] = None,
    prescreen_stride: Annotated[Optional[int], typer.Option("--prescreen-stride", help="The prescreen's closing of the labelled draws: every k-th hand vertex (default: the sampler's, SampleConfig.prescreen_stride).", min=1)] = None,
    prescreen_steps: Annotated[Optional[int], typer.Option("--prescreen-steps", help="The prescreen's closing steps (default: the sampler's, SampleConfig.prescreen_steps).", min=1)] = None,
    epochs: Annotated[int, typer.Option("--epochs", min=1)] = 100,
    hidden: Annotated[int, typer.Option("--hidden", help="Hidden units per layer.", min=1)] = 32,
    seed: Annotated[int, typer.Option("--seed")] = 0,
    workers: Annotated[int, typer.Option("--workers", help="Processes labelling objects.", min=1)] = 2,
    ship: Annotated[Optional[str], typer.Option("--ship", help="Also copy the weights and card to graspkit/assets/models/NAME.safetensors.")] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q")] = False,
) -> None:
    """Train the learned sampler's hold ranker: the sampler's draws on training-split objects, closed as it closes them
    and labelled by the strict hold test (resumable: labelled objects are kept in RUN/draws), then a small MLP per
    ranking stage. Measured on validation-split objects; use it with graspkit sample --ranker RUN/model.safetensors."""
    if not data.is_dir():
        raise usage_error(f"--data {data}: no such folder; make one with graspkit synth-dataset {data}")
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    from graspkit.cache import cache_dir
    from graspkit.errors import GraspkitError
    from graspkit.grasp.learned.data import split_recipes
    from graspkit.grasp.learned.labels import evaluate_ranker, fit_ranker, label_objects, load_labelled, ranker_card, resolved_closing
    from graspkit.grasp.learned.rank import N_FEATURES, RANKER_FORMAT, RankerConfig, gtta_label
    from graspkit.nn.weights import models_dir, save_weights

    out = out or Path("graspkit-out") / "train" / "hold_ranker"
    thumb_open_deg, prescreen_stride, prescreen_steps = resolved_closing(thumb_open_deg, prescreen_stride, prescreen_steps)
    command = shlex.join(["graspkit", "train", "ranker", "--data", str(data), "--sampler", sampler, "--objects", str(objects), "--val-objects",
                          str(val_objects), "--wide-objects", str(wide_objects), "--val-wide-objects", str(val_wide_objects), "--draws", str(draws),
                          "--gtta-dirs", str(gtta_dirs), "--thumb-open-deg", f"{thumb_open_deg:g}",
                          "--prescreen-stride", str(prescreen_stride), "--prescreen-steps", str(prescreen_steps), "--epochs", str(epochs), "--hidden", str(hidden), "--seed", str(seed)])
    cfg = RankerConfig(hidden=hidden, epochs=epochs, seed=seed, gtta=gtta_dirs > 0)
    t0 = time.perf_counter()
    try:
        train_all, val_all = split_recipes(data, "train"), split_recipes(data, "val")
        step = max(1, len(train_all) // objects)
        train, val = train_all[::step][:objects], val_all[:val_objects]
        train += _wide(train_all, train, wide_objects, spaced=True)
        val += _wide(val_all, val, val_wide_objects, spaced=False)
        vhacd = str(cache_dir("vhacd"))
        with Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed}/{task.total}"), TimeRemainingColumn(),
                      TextColumn("{task.fields[terms]}"), console=err_console, disable=quiet) as progress:
            tasks: dict = {}

            def report(stage, done, total, terms=""):
                if stage not in tasks:
                    tasks[stage] = progress.add_task(stage, total=total, terms="")
                progress.update(tasks[stage], completed=done, terms=terms)

            # seeds: training objects from seed * 100003, validation from seed * 100003 + 50000 (never the same draws)
            va = label_objects(val, out / "val", draws, seed * 100003 + 50000, vhacd, sampler, workers, lambda d, n: report("label validation objects", d, n),
                               gtta_dirs, thumb_open_deg, prescreen_stride, prescreen_steps)
            tr = label_objects(train, out / "draws", draws, seed * 100003, vhacd, sampler, workers, lambda d, n: report("label training objects", d, n),
                               gtta_dirs, thumb_open_deg, prescreen_stride, prescreen_steps)
            tdata, vdata = load_labelled(tr), load_labelled(va)
            net, history = fit_ranker({s: tdata[s] for s in ("coarse", "full")}, tdata["hold"], cfg,
                                      lambda stage, d, n, loss: report(f"fit {stage}", d, n, f"loss {loss:.3g}"),
                                      gtta_label(tdata["gtta"]) if cfg.gtta else None)
    except GraspkitError as exc:
        err_console.print(f"[bold red]error:[/] {exc}")
        raise typer.Exit(1) from exc
    measured = evaluate_ranker(net, vdata)
    measured_wide = evaluate_ranker(net, load_labelled(va[val_objects:])) if len(va) > val_objects else None
    config = {"ranker": asdict(cfg), "features": N_FEATURES}
    card = ranker_card(net, cfg, history, config, data, sampler, train, val, step, draws, tdata, vdata, measured, measured_wide, command,
                       time.perf_counter() - t0, gtta_dirs)
    path = save_weights(net, config, out / "model.safetensors", card, format=RANKER_FORMAT)
    if ship:
        save_weights(net, config, models_dir() / f"{ship}.safetensors", card, format=RANKER_FORMAT)
    if not quiet:
        f = measured["full"]
        err_console.print(f"{path}: {card['parameters']:,} parameters; validation ({measured['objects']} objects, {measured['draws']} draws): "
                          f"AUC {f['auc']['ranker']:.3f} (evenness {f['auc']['evenness']:.3f}), best 2 of {draws} hold "
                          f"{f['hold_pct_best_2']['ranker']:.1f} % (evenness {f['hold_pct_best_2']['evenness']:.1f} %)")
    raise typer.Exit(0)


@app.command("deform")
def deform(
    data: Annotated[Optional[list[Path]], typer.Option("--data", help="A graspkit synth-deform folder; repeat to train on several (each keeps its own held-back split). Default data/deform.")] = None,
    out: Annotated[Optional[Path], typer.Option("--out", "-o", help="Run folder (checkpoint.pt, log.csv, model.safetensors, model.card.json); default graspkit-out/train/uformer.")] = None,
    model: Annotated[DeformKind, typer.Option("--model", help="uformer (the Mesh UFormer) or pointnet (the per-point regressor baseline).", case_sensitive=False)] = DeformKind.uformer,
    epochs: Annotated[int, typer.Option("--epochs", help="Epochs (each training pair once per epoch).", min=1)] = 8,
    batch: Annotated[int, typer.Option("--batch", help="Pairs per step.", min=1)] = 4,
    lr: Annotated[float, typer.Option("--lr", help="Adam learning rate (cosine decay to 2 %).")] = 1e-3,
    depth: Annotated[int, typer.Option("--depth", help="Point-transformer layers per level, encoder and decoder each.", min=1)] = 2,
    pe: Annotated[PositionEncoding, typer.Option("--pe", help="Position encoding: normal (distance and angle to the normal) or xyz.", case_sensitive=False)] = PositionEncoding.normal,
    contact: Annotated[ContactKind, typer.Option("--contact", help="Contact quantification: paper (hand-to-object) or object-to-hand (Table 2's ablation).", case_sensitive=False)] = ContactKind.paper,
    condition: Annotated[bool, typer.Option("--condition", help="Tell the model each press's material (Poisson ratio, the FEM's held share); graspkit deform --poisson then sets it.")] = False,
    tail_weight: Annotated[float, typer.Option("--tail-weight", help="Weight of a loss on each pair's worst 1 % of vertices (mm), for the per-pair maximum error; 0: the paper's losses only.", min=0.0)] = 0.0,
    seed: Annotated[int, typer.Option("--seed")] = 0,
    threads: Annotated[int, typer.Option("--threads", help="Torch threads (0: torch's default).", min=0)] = 0,
    device: Annotated[str, typer.Option("--device", help=DEVICE_HELP)] = "cpu",
    max_shards: Annotated[Optional[int], typer.Option("--max-shards", help="Use only the first N shards (quick runs, tests).", min=1)] = None,
    ship: Annotated[Optional[str], typer.Option("--ship", help="Also copy the weights and card to graspkit/assets/models/NAME.safetensors.")] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q")] = False,
) -> None:
    """Train the learned deformation on FEM pairs; the dataset's held-back objects are the validation set and are never
    trained on. Writes the weights (safetensors) and a model card; use them with graspkit deform --model RUN/model.safetensors."""
    model, pe, contact = c.value(model), c.value(pe), c.value(contact)
    from graspkit.errors import GraspkitError
    from graspkit.grasp.learned.train import check_device

    try:
        dev = check_device(device)
    except GraspkitError as exc:
        raise usage_error(str(exc)) from exc
    folders = data or [Path("data/deform")]
    for d in folders:
        if not d.is_dir():
            raise usage_error(f"--data {d}: no such folder; make one with graspkit synth-deform {d}")
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    from graspkit.deform.learned.data import load_deform_data, merge_deform_data
    from graspkit.deform.learned.train import DeformTrainConfig, train_deform
    from graspkit.deform.learned.uformer import DEFORM_FORMAT, DeformLossWeights, DeformModelConfig, DeformNet
    from graspkit.nn.weights import models_dir, save_weights

    out = out or Path("graspkit-out") / "train" / model
    command = shlex.join(["graspkit", "train", "deform", "--model", model, *[a for d in folders for a in ("--data", str(d))], "--epochs", str(epochs), "--batch", str(batch),
                          "--lr", str(lr), "--depth", str(depth), "--pe", pe, "--seed", str(seed)]
                         + (["--contact", contact] if contact != "paper" else []) + (["--condition"] if condition else [])
                         + (["--tail-weight", str(tail_weight)] if tail_weight else [])
                         + (["--max-shards", str(max_shards)] if max_shards else []) + (["--threads", str(threads)] if threads else [])
                         + (["--device", device] if dev.type != "cpu" else []))
    cfg = DeformTrainConfig(model=DeformModelConfig(kind=model, depth=depth, pe=pe, contact=contact, condition=condition), weights=DeformLossWeights(tail=tail_weight),
                            epochs=epochs, batch=batch, lr=lr, seed=seed, threads=threads)
    try:
        with Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed}/{task.total}"), TimeRemainingColumn(),
                      TextColumn("{task.fields[terms]}"), console=err_console, disable=quiet) as progress:
            n_sh = sum(len(sorted(d.glob("shard_*.npz"))[:max_shards]) for d in folders)
            t_load = progress.add_task("inputs", total=n_sh, terms="")
            parts = [load_deform_data(d, cfg.model, max_shards=max_shards, progress=lambda: progress.advance(t_load)) for d in folders]
            ds = merge_deform_data(parts)
            progress.update(t_load, completed=n_sh)
            task = progress.add_task("train", total=None, terms="")

            def report(done, total, terms):
                shown = " ".join(f"{k} {v:.3g}" for k, v in terms.items() if k in ("loss", "error_mm", "chamfer"))
                progress.update(task, completed=done, total=total, terms=shown)

            state = train_deform(ds, cfg, out, progress=report, device=dev)
    except GraspkitError as exc:
        err_console.print(f"[bold red]error:[/] {exc}")
        raise typer.Exit(1) from exc
    from graspkit.deform.learned.train import deform_model_card
    from graspkit.nn.training import plain_config, trained_model

    net, config = trained_model(out, DeformNet(cfg.model)), plain_config(cfg)
    card = deform_model_card(net, cfg, ds, parts, folders, state, command, dev)
    path = save_weights(net, config, out / "model.safetensors", card, format=DEFORM_FORMAT)
    if ship:
        save_weights(net, config, models_dir() / f"{ship}.safetensors", card, format=DEFORM_FORMAT)
    if not quiet:
        v = card["validation"]["final"] or {}
        err_console.print(f"{path}: {card['parameters']:,} parameters, {card['training_seconds']:.0f} s, validation error {v.get('error_mm', float('nan')):.3f} mm")
    raise typer.Exit(0)
