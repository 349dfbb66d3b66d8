"""Every figure of the stages, so that each stage script holds only its method.

One function per figure file; each takes the arrays it draws (no argparse namespaces) and
writes atomically through gib.io.save_figure. Figure text uses the paper's symbols (k, d,
beta, rho) even where the code names differ (see README "Notation").

    01_collect.py   plot_collect_paths, plot_collect_frames
    02_bed.py       plot_bed_weights, plot_bed_loss
    03_segment.py   plot_segments
    04_score.py     save_score_figures: plot_scores_ranked, plot_latent_pca, plot_mahalanobis_demo (pick_plot_demos)
    06_eval.py      plot_success, plot_learning_curve, plot_rho_sweep
"""
from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np

from gib.io import SUBTASK_NAMES, UserError, save_figure, signal_bounds, subtask_rows


def pyplot():
    """matplotlib.pyplot on the file-only Agg backend (the one place that sets the backend)."""
    import matplotlib

    matplotlib.use("Agg")
    # text from files (method, subtask and operator names) is data, never markup: '$' is drawn as '$'
    matplotlib.rcParams["text.parse_math"] = False
    import matplotlib.pyplot as plt

    return plt


# ----------------------------------------------------------------------------
# 01_collect.py: the collected demonstrations
# ----------------------------------------------------------------------------
def plot_collect_paths(demos, path, error_names):
    """End-effector paths: expert (grey) against lay users (good subtasks blue, bad ones red)."""
    plt = pyplot()

    from gib import robot
    from gib.env import DrawerEnv

    fig, axes = plt.subplots(1, 3, figsize=(17, 5.6))
    markers = dict(zip(error_names, "oXsP^D*"))
    n_exp = sum(d["operator"] == "expert" for d in demos)
    n_lay = len(demos) - n_exp

    def draw_scene(ax):
        cy, hw = robot.CAB_Y, robot.DRAWER_WID / 2 + 0.02
        ax.add_patch(plt.Rectangle((cy - hw, robot.CAB_FRONT_X), 2 * hw, robot.DRAWER_LEN + 0.05, fill=False,
                                   ec="saddlebrown", lw=1.5, label="cabinet"))
        op = np.mean(DrawerEnv.DRAWER_OPEN0)
        ax.add_patch(plt.Rectangle((cy - robot.DRAWER_WID / 2, robot.CAB_FRONT_X - op), robot.DRAWER_WID, op,
                                   fill=True, fc="burlywood", alpha=0.35, ec="peru", label="open drawer"))
        ax.add_patch(plt.Rectangle((DrawerEnv.OBJ_Y[0], DrawerEnv.OBJ_X[0]), np.ptp(DrawerEnv.OBJ_Y),
                                   np.ptp(DrawerEnv.OBJ_X), fill=False, ec="green", ls="--", lw=1.2,
                                   label="broccoli start region"))
        ax.set_xlabel("y (m)")
        ax.set_ylabel("x (m, away from the robot)")
        ax.set_xlim(0.25, -0.36)
        ax.set_ylim(0.3, 0.86)
        ax.set_aspect("equal")

    for d in demos:
        p = d["obs"]["robot0_eef_pos"]
        for j, (a, b) in enumerate(signal_bounds(d["signals"], SUBTASK_NAMES, d["T"])):
            if a >= b:
                continue
            seg = p[a:min(b + 1, d["T"])]
            if d["operator"] == "expert":
                axes[0].plot(seg[:, 1], seg[:, 0], color="0.45", lw=0.7, alpha=0.6)
                axes[2].plot(seg[:, 1], seg[:, 2], color="0.6", lw=0.7, alpha=0.5, zorder=1)
            else:
                bad = d["good"][j] == 0
                kw = dict(color="tab:red" if bad else "tab:blue", lw=1.2 if bad else 0.8, alpha=0.85 if bad else 0.6,
                          zorder=3 if bad else 2)
                axes[1].plot(seg[:, 1], seg[:, 0], **kw)
                if bad:
                    axes[2].plot(seg[:, 1], seg[:, 2], **kw)
        if d["operator"] != "expert":
            for t, e in d["events"]:
                if e in markers:
                    q = p[min(t, d["T"] - 1)]
                    axes[1].scatter(q[1], q[0], marker=markers[e], s=55, c="k", zorder=5)
    draw_scene(axes[0])
    axes[0].set_title(f"Expert: {n_exp} demos")
    draw_scene(axes[1])
    axes[1].set_title(f"Lay users: {n_lay} demos (blue good subtask, red bad)")
    for e, mk in markers.items():
        axes[1].scatter([], [], marker=mk, c="k", label=e)
    axes[0].legend(loc="upper center", bbox_to_anchor=(0.5, -0.12), fontsize=8, ncol=3)
    axes[1].legend(loc="upper center", bbox_to_anchor=(0.5, -0.12), fontsize=8, ncol=3,
                   title="where each error happens", title_fontsize=8)
    ax = axes[2]
    ax.set_xlim(0.25, -0.36)
    ax.axhline(0, color="k", lw=0.8)
    ax.axvspan(robot.CAB_Y - robot.DRAWER_WID / 2, robot.CAB_Y + robot.DRAWER_WID / 2, color="burlywood", alpha=0.3,
               label="drawer")
    ax.plot([], [], color="0.6", label="expert")
    ax.plot([], [], color="tab:red", label="lay, bad subtasks")
    ax.set_xlabel("y (m)  (broccoli on the left, drawer on the right)")
    ax.set_ylabel("z (m, hand height)")
    ax.set_title("Seen from the robot: hand height along the way")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.12), fontsize=8, ncol=3)
    fig.suptitle("01_collect: end-effector paths, one line per subtask; ground-truth bad subtasks in red")
    save_figure(fig, path)


def demo_habits(d):
    """What a demo shows of its demonstrator's habits, measured from the data: the median hand
    speed while moving (m per step) and the carry height (90th percentile of the hand's height)."""
    p = np.asarray(d["obs"]["robot0_eef_pos"], float)
    v = np.linalg.norm(np.diff(p, axis=0), axis=1)
    moving = v[v > 0.002]
    return float(np.median(moving)) if len(moving) else 0.0, float(np.percentile(p[:, 2], 90))


def plot_collect_users(demos, path):
    """01 --config crowd: one dot per demo at its measured speed and carry height, coloured by its
    operator; hollow where the demo has a bad subtask. A user's demos cluster; users differ."""
    plt = pyplot()

    fig, ax = plt.subplots(figsize=(7, 4.8))
    ops = sorted({d["operator"] for d in demos}, key=lambda o: (o != "expert", o))
    lay = [o for o in ops if o != "expert"]
    colors = {"expert": "0.3", **{o: plt.cm.tab10(i % 10) for i, o in enumerate(lay)}}
    for op in ops:
        mine = [d for d in demos if d["operator"] == op]
        h = np.array([demo_habits(d) for d in mine])
        bad = np.array([bool((np.asarray(d["good"]) == 0).any()) for d in mine])
        c = colors[op]
        ax.scatter(1000 * h[~bad, 0], h[~bad, 1], color=c, s=30, label=f"{op} ({len(mine)}; filled: no bad subtask)"
                   if (~bad).any() else None)
        ax.scatter(1000 * h[bad, 0], h[bad, 1], facecolors="none", edgecolors=[c], s=30,
                   label=None if (~bad).any() else f"{op} ({len(mine)})")
    ax.set(xlabel="median hand speed while moving (mm per 20 Hz step)", ylabel="carry height (m, 90th percentile of z)",
           title="01 --config crowd: each demonstrator's habits, one dot per demo\n(hollow: the demo has a bad subtask)")
    ax.legend(fontsize=7, loc="best")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path)


def plot_collect_frames(env, demo, path, error_names, n=10):
    """A filmstrip of one lay demo, replayed from its `states`: each frame names its subtask and label."""
    plt = pyplot()

    T = demo["T"]
    bounds = signal_bounds(demo["signals"], SUBTASK_NAMES, T)
    # frames: the start, just after each error, each subtask's end, the last step; then fill the gaps
    err = [(t, e) for t, e in demo["events"] if e in error_names]
    must = {0, T - 1} | {min(T - 1, t + 1) for t, _ in err} | {min(T - 1, t + 10) for t, _ in err}
    must |= {min(b, T) - 1 for _, b in bounds}
    idx = sorted(must)[:n]
    while len(idx) < n and len(idx) < T:
        g = int(np.argmax(np.diff(idx)))
        idx.insert(g + 1, (idx[g] + idx[g + 1]) // 2)
    rows = 2
    cols = int(np.ceil(len(idx) / rows))
    fig, axes = plt.subplots(rows, cols, figsize=(2.6 * cols, 3.1 * rows))
    near = {min(T - 1, t + 1): e for t, e in err}
    for ax, t in zip(axes.flat, idx):
        env.set_state(demo["states"][t])
        ax.imshow(env.render("agentview", 200))
        j = next((j for j, (a, b) in enumerate(bounds) if a <= t < b), 2)
        g = int(demo["good"][j])
        tag = {1: "good", 0: "BAD (" + demo["errors"][j] + ")", -1: "never attempted"}[g]
        title = f"t={t}: {SUBTASK_NAMES[j]}, {tag}"
        if t in near:
            title += f"\n<- {near[t]} happens here"
        ax.set_title(title, fontsize=8, color="tab:red" if g == 0 else "k")
        ax.axis("off")
    for ax in list(axes.flat)[len(idx):]:
        ax.axis("off")
    ev = "; ".join(f"t={t} {e}" for t, e in demo["events"])
    fig.suptitle(f"One lay demonstration, replayed from its recorded states (agentview camera)\n"
                 f"labels {list(int(x) for x in demo['good'])} (1 good, 0 bad, -1 never attempted); "
                 f"events: {ev}", fontsize=9)
    save_figure(fig, path)


# ----------------------------------------------------------------------------
# 02_bed.py: BED's weights and loss
# ----------------------------------------------------------------------------
OP_COLOURS = {"expert": "tab:blue", "lay, error-free": "tab:green", "lay, bad subtask": "tab:red", "lay": "tab:red",
              None: "tab:gray"}


def plot_bed_weights(path, hist_w, hist_r, operators, warmup, size_weight, m):
    """operators: each demo's group (02's demo_groups: 'expert', 'lay, error-free', 'lay, bad subtask', None)."""
    plt = pyplot()
    from matplotlib.patches import Patch

    N = hist_w.shape[1]
    fig, (a, b) = plt.subplots(1, 2, figsize=(12, 4.2), gridspec_kw=dict(width_ratios=[3, 2]))
    ops = [o if o in OP_COLOURS else None for o in operators]
    if warmup:
        a.axvspan(0, warmup, color="0.92", zorder=0)
        a.text(warmup / 2, 0.5, "warm-up:\nw held at 1", ha="center", va="center", fontsize=9, color="0.3")
    for i in range(N):
        a.plot(hist_w[:, i], color=OP_COLOURS[ops[i]], alpha=0.5, lw=1)
    for o in dict.fromkeys(ops):
        a.plot([], [], color=OP_COLOURS[o], label=o or "unknown operator")
    a.set(xlabel="epoch", ylabel="w_i", title="BED weight w_i of each demonstration during training",
          ylim=(-0.05, 1.05))
    a.legend(loc="center right")
    # why: w_i goes to 0 when its inconsistency r_i = dL/dw_i (size prior aside) exceeds
    # lambda = 2k(mN - sum w), the pull of the size prior
    r = hist_r[-20:].mean(0)
    w = hist_w[-1]
    lam = 2 * size_weight * (m * N - w.sum())   # the paper's 2k(mN - sum w)
    order = np.argsort(r, kind="stable")
    b.bar(np.arange(N), r[order], width=0.9, color=[OP_COLOURS[ops[i]] for i in order],
          hatch=None, edgecolor=["k" if w[i] < 0.5 else "none" for i in order], linewidth=0.6)
    b.axhline(lam, color="k", ls="--", lw=1)
    b.text(0, lam, f" lambda = 2k(mN - sum w) = {lam:.2f}", va="bottom", fontsize=8)
    b.set_yscale("log")
    b.set(xlabel="demos, sorted by inconsistency", ylabel="r_i  (log)",
          title="final inconsistency r_i: above lambda -> w_i = 0")
    handles = [Patch(color=OP_COLOURS[o], label=o or "unknown") for o in dict.fromkeys(ops)]
    handles.append(Patch(facecolor="white", edgecolor="k", label="rejected (w_binary = 0)"))
    b.legend(handles=handles, loc="upper left", fontsize=8)
    fig.tight_layout()
    save_figure(fig, path)


def plot_bed_loss(path, hist_terms, c, h, q, size_weight, warmup):
    plt = pyplot()

    names = [f"action  c={c:g}", f"goal  h={h:g}", f"path  q={q:g}",
             f"size prior  k={size_weight:g}", "total L"]
    fig, axes = plt.subplots(1, 5, figsize=(16, 3.4))
    for j, ax in enumerate(axes):
        ax.plot(hist_terms[:, j], lw=1)
        if warmup:
            ax.axvline(warmup, color="0.5", ls=":", lw=1)
        ax.set(title=names[j], xlabel="epoch")
        ax.set_yscale("log")
    axes[0].set_ylabel("value of the Eq. 3 term (log)")
    fig.suptitle("BED loss (Eq. 3), term by term (dotted: end of warm-up, w starts to move)")
    fig.tight_layout()
    save_figure(fig, path)


# ----------------------------------------------------------------------------
# 03_segment.py: the segmentation against the env signals
# ----------------------------------------------------------------------------
def plot_segments(path, names, demos, hb, eb, widths, subtask_names, stats, by_group, by_group_alt, rule, alt_rule):
    plt = pyplot()

    k = len(subtask_names)
    colors = ["tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown"]
    err = np.abs(hb[:, :k - 1, 1] - eb[:, :k - 1, 1]).sum(axis=1)
    # the left panel shows a clean reference demo: the first expert demo, else (the crowd has no expert)
    # the first demo without a labelled error, else demo 0
    expert_ix = [i for i, d in enumerate(demos) if d["operator"] == "expert"]
    clean_ix = [i for i, d in enumerate(demos) if d["gt_errors"] is not None and not any(d["gt_errors"])]
    if expert_ix:
        ex, ex_label = expert_ix[0], "an expert demo"
    elif clean_ix:
        ex, ex_label = clean_ix[0], "a demo with no labelled error"
    else:
        ex, ex_label = 0, "the first demo"
    others = [i for i in range(len(demos)) if i != ex] or [ex]
    worst = others[int(np.argmax(err[others]))]
    fig = plt.figure(figsize=(13, 8.5))
    gs = fig.add_gridspec(2, 2, height_ratios=[1, 1])
    for col, (i, label) in enumerate([(ex, ex_label), (worst, "the demo the heuristic gets most wrong")]):
        ax = fig.add_subplot(gs[0, col])
        z = demos[i]["obs"]["robot0_eef_pos"][:, 2]
        t = np.arange(len(z))
        for j in range(k):
            s, e = eb[i, j]
            if e > s:
                ax.axvspan(s, e, color=colors[j], alpha=0.15, label=f"env: {subtask_names[j]}")
        ax.plot(t, z, "k-", lw=1.2, label="end-effector z (m)")
        ax2 = ax.twinx()
        ax2.plot(t, widths[i], color="tab:red", lw=1.0, alpha=0.8, label="gripper opening (m)")
        ax2.set_ylabel("gripper opening (m)", color="tab:red")
        for j in range(k - 1):
            if hb[i, j, 1] < len(z):
                ax.axvline(hb[i, j, 1], color="k", ls="--", lw=1.2,
                           label="heuristic boundary" if j == 0 else None)
        errs = ", ".join(e for e in (demos[i]["gt_errors"] or []) if e) or "none"
        ax.set_title(f"{names[i]} ({label})\noperator={demos[i]['operator']}, errors: {errs}", fontsize=9)
        ax.set_xlabel("step")
        ax.set_ylabel("end-effector z (m)")
        h1, l1 = ax.get_legend_handles_labels()
        h2, l2 = ax2.get_legend_handles_labels()
        ax.legend(h1 + h2, l1 + l2, fontsize=7, loc="upper right")

    ax = fig.add_subplot(gs[1, 0])
    x = np.arange(k)
    ax.bar(x - 0.2, [s["mae_start"] for s in stats], 0.4, label="start boundary")
    ax.bar(x + 0.2, [s["mae_end"] for s in stats], 0.4, label="end boundary")
    ax.set_xticks(x, [f"{n}\n(IoU {s['iou']:.2f}, n={s['n']})" for n, s in zip(subtask_names, stats)])
    ax.set_ylabel("mean |heuristic - env| (steps)")
    ax.set_title("Heuristic vs env-signal boundaries, per subtask")
    ax.legend(fontsize=8)

    ax = fig.add_subplot(gs[1, 1])
    groups = sorted(by_group, key=lambda g: (g != "expert", g))
    y = np.arange(len(groups))
    h = 0.8 / k
    for j in range(k - 1):
        ax.barh(y + (j - (k - 1) / 2) * h, [by_group[g]["mae"][j] for g in groups], h,
                color=colors[j], label=f"end of {subtask_names[j]}")
    ax.barh(y + ((k - 1) - (k - 1) / 2) * h, [by_group_alt[g]["mae"][k - 2] for g in groups], h, color="white",
            edgecolor=colors[k - 2], hatch="///", label=f"end of {subtask_names[k - 2]}, --place-rule {alt_rule}")
    ax.set_yticks(y, [f"{g} (n={by_group[g]['n']})" for g in groups], fontsize=8)
    ax.invert_yaxis()
    ax.set_xlabel("mean |heuristic - env| (steps)")
    ax.set_title(f"Boundary error by error kind (--place-rule {rule});\n"
                 "retries break a naive script (the paper's Limitation)", fontsize=10)
    ax.legend(fontsize=8)
    fig.suptitle("Stage 03: subtask segmentation from gripper and end-effector-height cues", fontsize=12)
    fig.tight_layout()
    save_figure(fig, path)


# ----------------------------------------------------------------------------
# 04_score.py: the paper's Fig. 2 and Fig. 4 on our data, and the ranking itself
# ----------------------------------------------------------------------------
GT_COLOR = {1: "tab:green", 0: "tab:red", -1: "0.6"}


GT_LABEL = {1: "good (ground truth)", 0: "bad (ground truth)", -1: "no label"}


GT_SHORT = {1: "good", 0: "bad", -1: "no label"}


def plot_scores_ranked(path, scores, beta, present, gt_good, subtask_names, rho, auroc, method,
                       score_label="mean Mahalanobis d"):
    plt = pyplot()

    ii, jj = np.nonzero(present)
    order = np.argsort(-scores[ii, jj], kind="stable")
    ii, jj = ii[order], jj[order]
    markers = ["o", "s", "^", "D", "v", "P", "X"]
    fig, ax = plt.subplots(figsize=(10, 4.5))
    rank = np.arange(1, len(ii) + 1)
    for j, name in enumerate(subtask_names):
        for g in (1, 0, -1):
            sel = (jj == j) & (gt_good[ii, jj] == g)
            if sel.any():
                ax.scatter(rank[sel], scores[ii[sel], jj[sel]], c=GT_COLOR[g], marker=markers[j % 7], s=22,
                           edgecolors="k", linewidths=0.3, label=f"{name}, {GT_LABEL[g]}")
    if rho > 0:
        ax.axvline(rho + 0.5, color="k", ls="--", lw=1.2)
        ax.text(rho + 0.5, ax.get_ylim()[1], f"  rho = {rho}: left of the line beta = 0", va="top", fontsize=9)
    ax.set_yscale("log")
    ax.set_xlabel("rank (1 = most deviating subtask)")
    ax.set_ylabel(f"subtask score: {score_label}")
    a = "n/a" if auroc is None else f"{auroc:.3f}"
    ax.set_title(f"{method}: every present subtask ranked by its score\n(AUROC vs ground truth {a})")
    ax.legend(fontsize=7, ncol=3, loc="upper right", bbox_to_anchor=(1.0, 0.9))
    fig.tight_layout()
    save_figure(fig, path)


def whiten_by_phase(z, rows, per_phase, step_phase, cond_max):
    """(len(rows), d) u = Lambda^-1/2 V^T (z_t - mu) for each row t, with (mu, Sigma) the Gaussian of
    its phase step_phase[t] (per_phase[b]: 04's gib_scores, one subtask) and Sigma's eigenvalues
    floored as in Eq. 6, so |u| is the step's d."""
    U = np.zeros((len(rows), z.shape[1]))
    for b, g in enumerate(per_phase):
        lam, V = np.linalg.eigh(g["Sigma"])
        W = V / np.sqrt(np.maximum(lam, max(float(lam.max()), 1e-12) / cond_max))
        m = step_phase[rows] == b
        U[m] = (z[rows[m]] - g["mu"]) @ W
    return U


def plot_latent_pca(path, z, B, starts, gt_good, gaussians, subtask_names, cond_max, seed=0, step_phase=None):
    """Latents of each subtask whitened by its good-demo Gaussian, on their top two principal axes.

    u = Lambda^-1/2 V^T (z - mu^j) makes N(mu^j, Sigma^j) the unit normal, so |u| = d of
    Eq. 6. The two axes shown are the principal axes of u over ALL demos' steps of the
    subtask (no ground truth used): where the data spread beyond the good demos' Gaussian.
    gaussians[j][b] is phase b's Gaussian of subtask j (04's --phases); step_phase (sum T_i,) the
    phase of every step (all 0 when None), so each step is whitened by its own phase's Gaussian.
    """
    plt = pyplot()
    from matplotlib.lines import Line2D
    from matplotlib.ticker import FuncFormatter

    N, k, _ = B.shape
    rng = np.random.default_rng(seed)
    step_phase = np.zeros(len(z), int) if step_phase is None else np.asarray(step_phase)
    fig, axes = plt.subplots(1, k, figsize=(5.2 * k, 4.8))
    axes = np.atleast_1d(axes)
    for j, ax in enumerate(axes):
        per_phase = gaussians[j]
        white = lambda r: whiten_by_phase(z, r, per_phase, step_phase, cond_max)  # noqa: E731
        rows = {lab: [np.r_[subtask_rows(starts, B, i, j)] for i in range(N) if gt_good[i, j] == lab]
                for lab in (1, -1, 0)}
        rows = {lab: np.concatenate(r) if r else np.zeros(0, int) for lab, r in rows.items()}
        allrows = np.concatenate(list(rows.values()))
        if not len(allrows):
            continue
        U = white(allrows)
        P = np.linalg.svd(U - U.mean(0), full_matrices=False)[2][:2].T               # top two principal axes
        for lab, cap, alpha, size in ((0, 2000, 0.45, 5), (-1, 1500, 0.45, 5), (1, 4000, 0.3, 4)):  # good on top
            r = rows[lab]
            if not len(r):
                continue
            if len(r) > cap:
                r = rng.choice(r, cap, replace=False)
            Q = white(r) @ P
            ax.scatter(Q[:, 0], Q[:, 1], s=size, alpha=alpha, c=GT_COLOR[lab], rasterized=True, linewidths=0)
        t = np.linspace(0, 2 * np.pi, 200)
        for rad in (1, 2, 3):
            ax.plot(rad * np.cos(t), rad * np.sin(t), "k-" if rad == 1 else "k:", lw=1)
        ax.plot(0, 0, "k+", ms=12, mew=2)
        ax.set_xscale("symlog", linthresh=3)
        ax.set_yscale("symlog", linthresh=3)
        ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
        ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
        ax.set_aspect("equal", adjustable="datalim")
        n_steps = sum(g["n"] for g in per_phase)
        what = "Gaussian" if len(per_phase) == 1 else f"{len(per_phase)} phase Gaussians"
        ax.set_title(f"subtask '{subtask_names[j]}' ({what} from {n_steps} steps of w = 1 demos)", fontsize=10)
        ax.set_xlabel("whitened principal axis 1 (symlog)")
        ax.set_ylabel("whitened principal axis 2 (symlog)")
        handles = [Line2D([], [], ls="", marker="o", color=GT_COLOR[lab], label=f"steps of {GT_LABEL[lab]} subtasks")
                   for lab in (1, 0, -1) if len(rows[lab])]
        handles += [Line2D([], [], ls="", marker="+", color="k", ms=8, mew=2, label="mu^j"),
                    Line2D([], [], color="k", label="1 sigma of N(mu^j, Sigma^j)"),
                    Line2D([], [], color="k", ls=":", label="2, 3 sigma")]
        ax.legend(handles=handles, fontsize=7, loc="best")
    by = ("its good-demo Gaussian (Eq. 5)" if all(len(g) == 1 for g in gaussians)
          else "the good-demo Gaussian of its phase (Eq. 5, 04's --phases)")
    fig.suptitle(f"BED latents z of each subtask, each step whitened by {by}: "
                 "distance from the centre is the Mahalanobis d of Eq. 6", fontsize=11)
    fig.tight_layout()
    save_figure(fig, path)


def plot_mahalanobis_demo(path, name, i, d, B, starts, scores, beta, gt_good, gt_errors, subtask_names, operator, cut,
                          score_label="mean Mahalanobis d"):
    plt = pyplot()

    k = B.shape[1]
    T = B[i, -1, 1]
    di = d[starts[i]:starts[i] + T]
    fig, ax = plt.subplots(figsize=(10, 3.8))
    for j in range(k):
        s, e = B[i, j]
        if e <= s:
            continue
        g = int(gt_good[i, j])
        ax.axvspan(s, e, color=GT_COLOR[g], alpha=0.15)
        ax.hlines(scores[i, j], s, e, colors="k", linestyles=":", lw=1.5)
        err = f"\n{gt_errors[i][j]}" if gt_errors[i][j] else ""
        ax.text((s + e) / 2, 0.98, f"{subtask_names[j]}: score {scores[i, j]:.2f}\n"
                f"GiB: beta = {beta[i, j]} ({'kept' if beta[i, j] else 'dropped'})\n"
                f"truth: {GT_SHORT[g]}{err}", transform=ax.get_xaxis_transform(), ha="center",
                va="top", fontsize=8)
        if s > 0:
            ax.axvline(s, color="tab:red", ls="--", lw=1.2)
    ax.plot(np.arange(T), di, color="tab:blue", lw=1.2, label="d(z_t, mu^j, Sigma^j), Eq. 6")
    ax.plot([], [], "k:", label=f"subtask score ({score_label})")
    if cut is not None:
        ax.axhline(cut, color="0.35", ls="-.", lw=1, label="rho cut: scores above it get beta = 0")
    ax.plot([], [], color="tab:red", ls="--", label="subtask boundary")
    ax.set_yscale("log")
    ax.set_ylim(top=ax.get_ylim()[1] * 6)
    ax.set_xlabel("step")
    ax.set_ylabel("Mahalanobis distance d")
    ax.set_title(f"{name} ({operator}): distance of each latent step to its subtask's good-demo Gaussian "
                 f"(background: ground truth)", fontsize=9)
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    save_figure(fig, path)


def pick_plot_demos(spec, names, scores, gt_good, operators) -> dict:
    """{figure label: demo index}. 'auto': 'contrast', the demo with the clearest good-vs-bad contrast
    (like the paper's Fig. 2), and 'expert', a typical expert demo where the data has experts (not the crowd); the file
    names do not depend on which demo a run picks. Otherwise each named demo under its own name."""
    if spec != "auto":
        want = [s.strip() for s in spec.split(",") if s.strip()]
        unknown = [w for w in want if w not in names]
        if unknown:
            raise UserError(f"--plot-demos: {unknown} not in the dataset (names like {names[0]})")
        return {w: names.index(w) for w in want}
    picks = {}
    contrast = [np.nanmax(np.where(gt_good[i] == 0, scores[i], np.nan)) - np.nanmin(np.where(gt_good[i] == 1, scores[i], np.nan))
                if (gt_good[i] == 0).any() and (gt_good[i] == 1).any() and np.isfinite(scores[i]).sum() >= 2 else -np.inf
                for i in range(len(names))]
    if np.isfinite(np.max(contrast)):
        picks["contrast"] = int(np.argmax(contrast))
    experts = [i for i, o in enumerate(operators) if o == "expert"]
    if experts:
        m = np.nanmean(scores[experts], axis=1)
        picks["expert"] = experts[int(np.argsort(m)[len(m) // 2])]
    if not picks:  # no labels and no experts: the demo of highest mean score
        picks["contrast"] = int(np.nanargmax(np.nanmean(scores, axis=1)))
    return picks


def score_figure_paths(folder, plot_demos) -> dict:
    """04's figure paths, known before any work (so they are checked before any write):
    {'ranked', 'pca', and one 'mahalanobis <label>' per pick_plot_demos label}."""
    folder = Path(folder)
    labels = ["contrast", "expert"] if plot_demos == "auto" else [s.strip() for s in plot_demos.split(",") if s.strip()]
    bad = [lab for lab in labels if not lab or "/" in lab or "\\" in lab or lab in (".", "..")]
    if bad or not labels:
        raise UserError(f"--plot-demos {plot_demos!r}: give demo names (e.g. demo_0,demo_5) or 'auto'")
    return {"ranked": folder / "scores_ranked.png", "pca": folder / "latent_pca.png",
            **{f"mahalanobis {lab}": folder / f"mahalanobis_{lab}.png" for lab in labels}}


def save_score_figures(paths: dict, x, m: dict, args, metrics):
    """04's gib figures: the ranking, the whitened latents (Fig. 4) and d over chosen demos (Fig. 2).
    The demos are picked (and unknown names refused) before the first figure is written."""
    from gib.scoring import step_phases

    scores, beta = m["scores"], m["beta"]
    picks = pick_plot_demos(args.plot_demos, x.names, scores, x.gt_good, x.operators)
    score_label = {"mean": "mean Mahalanobis d", "p90": "90th percentile of Mahalanobis d",
                   "sum": "sum of d / median good length"}[args.aggregate]
    pool = f", {1 + len(x.pool)} BED runs pooled" if x.pool else ""
    rule = f", rho by the {args.rho_rule} rule" if args.rho_was_auto else ", rho fixed"
    plot_scores_ranked(paths["ranked"], scores, beta, x.present, x.gt_good, x.subtask_names,
                       args.rho, metrics["auroc"] if metrics else None, f"GiB ({args.scoring}{pool}{rule})",
                       score_label + (" (geometric mean of the runs)" if x.pool else ""))
    plot_latent_pca(paths["pca"], x.z, x.B, x.starts, x.gt_good, m["gaussians"], x.subtask_names,
                    args.cond_max, step_phase=step_phases(x.B, x.starts, args.phases))
    ranked = np.sort(scores[x.present])[::-1]
    cut = float((ranked[args.rho - 1] + ranked[args.rho]) / 2) if 0 < args.rho < len(ranked) else None
    # with --bed-pool, d and the scores drawn over it are --bed's run alone (beta is the pool's), so no cut line
    d_scores, cut = (m["own_scores"], None) if x.pool else (scores, cut)
    written = [paths["ranked"], paths["pca"]]
    for label, i in picks.items():
        path = paths[f"mahalanobis {label}"]
        plot_mahalanobis_demo(path, x.names[i], i, m["d"], x.B, x.starts, d_scores, beta, x.gt_good, x.gt_errors,
                              x.subtask_names, x.operators[i], cut,
                              score_label=score_label + (" of --bed's run; beta from the pool" if x.pool else ""))
        written.append(path)
    print("wrote figures " + ", ".join(str(p) for p in written))


# ----------------------------------------------------------------------------
# 06: result table, learning curve, rho sweep
# ----------------------------------------------------------------------------
def plot_success(agg, names, path, eps, labels, paired_difference, ref="gib"):
    """06: the Table II analogue as bars (mean ± std over seeds, a dot per seed), and beside it
    GiB's paired difference to every other mask with its 95% bootstrap interval."""
    plt = pyplot()

    cols = [n.capitalize() for n in names] + ["Full task"]
    methods = list(agg)
    others = [m for m in methods if m != ref and paired_difference(agg, ref, m) is not None]
    fig, axes = plt.subplots(1, 2 if others else 1, figsize=(1.6 + 1.5 * len(methods) + (4 if others else 0), 4.4),
                             gridspec_kw=dict(width_ratios=[1.6 + 1.5 * len(methods), 4]) if others else None)
    ax = axes[0] if others else axes
    width = 0.8 / len(cols)
    colors = plt.cm.Blues(np.linspace(0.35, 0.75, len(cols) - 1)).tolist() + ["#d62728"]
    for c, (col, color) in enumerate(zip(cols, colors)):
        x = np.arange(len(methods)) + (c - (len(cols) - 1) / 2) * width
        v = [agg[m]["values"][:, c] for m in methods]
        mean = [a.mean() for a in v]
        err = [a.std(ddof=1) if len(a) > 1 else 0.0 for a in v]
        ax.bar(x, mean, width, yerr=err, capsize=2, color=color, label=col, edgecolor="k", linewidth=0.4)
        for xi, a in zip(x, v):  # each seed as a dot
            ax.plot(np.full(len(a), xi), a, "k.", ms=3)
    ax.set_xticks(np.arange(len(methods)))
    wrap = lambda t: "\n".join(textwrap.fill(line, 22) for line in t.split("\n"))  # noqa: E731
    ax.set_xticklabels([wrap(labels.get(m, m)) + f"\n({len(agg[m]['seeds'])} seed{'s' if len(agg[m]['seeds']) > 1 else ''})"
                        for m in methods], fontsize=7.5)
    ax.set_ylim(0, 1.2)
    ax.set_yticks(np.linspace(0, 1, 6))
    ax.set_ylabel("success rate\n(bars: mean ± std over seeds; dots: seeds)", fontsize=9)
    ax.set_title(f"Diffusion Policy success by training-data mask ({'/'.join(map(str, eps))} episodes per seed)",
                 fontsize=10)
    ax.legend(ncol=len(cols), fontsize=8, loc="upper left")
    ax.grid(axis="y", alpha=0.3)
    if others:
        ax2 = axes[1]
        for y, m in enumerate(others):
            d, lo, hi = paired_difference(agg, ref, m)
            color = "#2ca02c" if lo > 0 else ("#d62728" if hi < 0 else "0.4")
            ax2.errorbar([d], [y], xerr=[[d - lo], [hi - d]], fmt="o", color=color, capsize=4)
        ax2.axvline(0, color="k", lw=0.8)
        ax2.set_yticks(range(len(others)))
        # the method's name only: a second label line (the harm study's detection counts) is under the bars
        ax2.set_yticklabels([wrap(labels.get(m, m).split("\n")[0]) for m in others], fontsize=7.5)
        ax2.invert_yaxis()
        ax2.set_xlabel(f"{labels.get(ref, ref)} − method, full task\n(paired, 95% bootstrap CI)")
        ax2.set_title(f"difference (green: {labels.get(ref, ref)} higher, red: lower, grey: no call)", fontsize=9)
        ax2.grid(axis="x", alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path)


def plot_learning_curve(curves, default, chosen, reached, out, labels):
    """06 --learning-curve: full-task success against training steps, one line per (denoiser, mask),
    mean and 95% interval, a dot per seed; the chosen budget as a dotted line."""
    plt = pyplot()

    fig, ax = plt.subplots(figsize=(7, 4.5))
    colors = {"oracle": "#1f77b4", "all": "#ff7f0e"}
    budgets = sorted({p["steps"] for pts in curves.values() for p in pts})
    for (den, m), pts in curves.items():
        x = np.array([p["steps"] for p in pts])
        y = np.array([p["mean"] for p in pts])
        err = np.array([[p["mean"] - p["lo"] for p in pts], [p["hi"] - p["mean"] for p in pts]])
        ls = "-" if den == default else "--"
        ax.errorbar(x, y, yerr=err, ls=ls, marker="o", capsize=3, color=colors.get(m),
                    label=f"{labels.get(m, m)}, {den} denoiser")
        for p in pts:
            ax.plot(np.full(len(p["per_seed"]), p["steps"]), p["per_seed"], ".", color=colors.get(m, "k"), ms=4, alpha=0.7)
    ax.axvline(chosen, color="gray", ls=":", lw=1.2)
    note = f"smallest budget on the plateau:\n{chosen} steps" if reached else \
        f"plateau not reached:\nstill rising at {chosen} steps"
    ax.text(0.02, 0.97, note, transform=ax.transAxes, fontsize=8, color="0.3", va="top")
    ax.set_xscale("log")
    ax.set_xticks(budgets)
    ax.set_xticklabels([str(b) for b in budgets])
    ax.minorticks_off()
    ax.set_xlabel("training budget (gradient steps)")
    ax.set_ylabel("full-task success")
    eps = sorted({p["episodes"] for pts in curves.values() for p in pts})
    ax.set_title(f"Learning curve (mean and 95% CI over seeds and {'/'.join(map(str, eps))} paired episodes; dots: seeds)",
                 fontsize=9)
    ax.set_ylim(0, 1.05)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="center left")
    save_figure(fig, out)


def plot_rho_sweep(rhos, full, sub, names, out, marks=None):
    """06 --rho-sweep (the paper's Fig. 5): full-task success against rho, subtasks dashed;
    marks {label: rho}: vertical lines (GiB's default rho, the number of bad subtasks)."""
    plt = pyplot()

    fig, ax = plt.subplots(figsize=(6, 4))
    for j, n in enumerate(names):
        ax.plot(rhos, [s[:, j].mean() for s in sub], "--", marker=".", alpha=0.6, label=f"{n} (in order)")
    mean = np.array([a.mean() for a in full])
    err = np.array([a.std(ddof=1) if len(a) > 1 else 0.0 for a in full])
    ax.errorbar(rhos, mean, yerr=err, color="#d62728", marker="o", lw=2, capsize=3, label="full task")
    for x, a in zip(rhos, full):
        ax.plot(np.full(len(a), x), a, "k.", ms=4)
    best = rhos[int(np.argmax(mean))]
    ax.axvline(best, color="gray", ls=":", lw=1)
    # at most three marks (06 passes two); colours the subtask lines (C0-C2) and the full task do not use
    for (label, x), c in zip((marks or {}).items(), ("#9467bd", "#8c564b", "#7f7f7f")):
        ax.axvline(x, color=c, ls="-.", lw=1.2, label=f"{label}: ρ={x}")
    ax.set_xlabel("ρ (subtasks removed by GiB)")
    ax.set_ylabel("success rate")
    nseeds = sorted({len(a) for a in full})
    ax.set_title(f"GiB: success against ρ (best ρ={best}; {'/'.join(map(str, nseeds))} seed(s) per point)")
    ax.set_ylim(0, 1.05)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    save_figure(fig, out)
