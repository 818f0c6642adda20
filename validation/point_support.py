"""Point, patch and surface pad support on the solid FE rail (issue #17): how the difference depends on the mesh.

Yang et al. (2023, §3.2) find that surface instead of point railpad support changes the rail acceleration peak at
950-1150 Hz by more than 41 % and near 2650 Hz by more than 44 %; the package's waveguide rail gives +0.7 % and
+3.3 % (validation/REPORT.md). The paper's point support is one FE node per pad. A point force on a 3D solid has
a singular displacement (Boussinesq: u ~ F / (E r)), so the static compliance of one node under it grows without
bound as the mesh is refined; whatever a point-node support changes through that compliance is a property of the
mesh, not of the track. A patch (a uniform pressure on a fixed rectangle of the foot bottom) has a finite one.

Rail on pads alone: a pinned CHN60 rail of 4 bays (2.52 m) on 3 of the track file's pads (0.63 m apart, 0.15 m
long, the refined scenario's FD Zener pad law, friction left out) at the inner bay ends, the rail's ends at the
outer ones: the pinned-pinned mode of the periodic track (nodes at the supports, wavelength twice the spacing) is
then a mode of the bare rail (on a pinned rail with half-bay overhangs the standing wave of that wavelength has its
antinodes at the pads instead, and the pinned-pinned peak is lost). The rail's modal damping is 0.02, its half-section
FE basis (`solid_rail_basis`, the y-symmetric family: every support here is symmetric and the load is on the
centre line) with modes to `F_MAX_HZ`, and four meshes: section sizes `MESHES` with the element length along the
rail refined with them (pad centres on node layers). Supports:

- surface: the foot-bottom line over the full width at 5 stations per pad (the coupled model's layout), each node
  its own spring with its share of the pad (paper Eq. 31-32);
- point: the pad as one spring on the foot-bottom centre node at the pad centre (what the paper may have meant;
  the ``foot`` section point of that node layer, the node of support "point");
- patch: one spring on the pressure-weighted mean displacement of a `PATCH_M` rectangle of the foot bottom
  (support "patch", `foot_patch_weights`);
- surface, k per node: the surface nodes each with the whole pad's stiffness (Eq. 31-32 without the division by
  N_face): a reading of the paper that makes the surface pad N_face times stiffer, for comparison.

The modal sum holds only the modes to f_max; the local compliance of a point node lives in the modes left out.
So the point and patch are also given their static correction: the pad point's residual flexibility
r = C - sum_r phi_r^2 / (omega_r^2 - sigma) (C = F^T (K - sigma M)^-1 F of the unreduced half model, sigma the
eigen solution's small negative shift) in series with the pad, k_eff = k / (1 + k r) ("+ static"): the FE
model with all its modes, to the quasi-static error of the modes above f_max.

Measured: the acceleration receptance (omega^2 |u_z / F_z| at the railhead, load and response at one point) at
midspan between pads 0 and 1 (x = 1.5 d) and above pad 1 (x = 2 d, the rail's centre), its peak in the paper's
bands `BANDS_HZ`, and the difference of each support from surface support there.

    python validation/point_support.py [--out validation/output/point_support]

Writes study.json, table.md, receptance.png and its section of validation/REPORT.md (`REPORT_HEADING`).
"""

import argparse
import json
import os
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import scipy.sparse as sp  # noqa: E402

from cvts_mbs.io import write_report_sections  # noqa: E402
from cvts_mbs.model import load_scenario  # noqa: E402
from cvts_mbs.modal.solid import SHIFT_HZ, factorise, solid_rail_basis, solid_rail_matrices  # noqa: E402

REPORT = Path(__file__).resolve().parent / "REPORT.md"
REPORT_HEADING = "## 10. Point, patch and surface pad support on the solid FE rail (issue #17)"
N_BAYS = 4
N_PADS = N_BAYS - 1
#: (section size m, element length along the rail m): 20, 16, 12, 8 mm sections, elements 0.63 / n m
#: (pad centres and the observation points on node layers).
MESHES = ((0.020, 0.63 / 12), (0.016, 0.63 / 16), (0.012, 0.63 / 20), (0.008, 0.63 / 30))
PATCH_M = (0.02, 0.02)
F_MAX_HZ = 6000.0
PAD_STATIONS = 5
BANDS_HZ = {"950-1150 Hz": (950.0, 1150.0), "2550-2750 Hz": (2550.0, 2750.0)}
FREQ_HZ = np.arange(200.0, 3500.0, 1.0)
SUPPORTS = ("surface", "point", "patch", "point + static", "patch + static", "surface, k per node")


def study_rail(section_m, element_m, spacing_m, pad_length_m):
    """Bases with patch and surface support on one mesh; the point support's rows are the patch basis' ``foot``
    nodes at the pad centres."""
    length = N_BAYS * spacing_m
    pads = spacing_m * np.arange(1, N_BAYS)
    common = dict(profile="chn60", length_m=length, ends="pinned", element_size_m=element_m, section_size_m=section_m,
                  f_max_hz=F_MAX_HZ, half=True, pad_positions_m=pads, pad_length_m=pad_length_m)
    started = time.perf_counter()
    patch = solid_rail_basis(support="patch", pad_patch_m=PATCH_M, **common)
    surface = solid_rail_basis(support="surface", pad_stations=PAD_STATIONS, **common)
    seconds = time.perf_counter() - started
    np.testing.assert_allclose(patch.frequencies_hz, surface.frequencies_hz, rtol=1e-9, atol=0.01)  # one eigen problem
    foot = patch.node_sets["foot"]
    point_rows = foot[[int(np.argmin(np.abs(patch.coordinates[foot, 0] - x))) for x in pads]]
    np.testing.assert_allclose(patch.coordinates[point_rows], np.column_stack([pads, 0 * pads, 0 * pads]), atol=1e-12)
    return patch, surface, point_rows, pads, seconds


def static_compliance(section_m, element_m, length_m, pads, patch_basis):
    """C = F^T (K - sigma M)^-1 F of the unreduced half model for a unit vertical force on the foot-bottom centre
    node (point) and as a uniform pressure on the patch, at each pad, (2, n_pads) m/N; and the residual
    flexibility r = C - sum_r phi_r^2 / (omega_r^2 - sigma) of the modes above f_max, (2, n_pads) m/N.

    Half model: for a y-symmetric load, the full section's compliance is 2 f^T A^-1 f with f = half the load on
    each half-section node (a node on the plane carries its whole load in the full model and half of it here)."""
    from cvts_mbs.modal.solid import foot_patch_weights

    rail = solid_rail_matrices("chn60", length_m, "pinned", element_m, section_m, half=True)
    sigma = -(2 * np.pi * SHIFT_HZ) ** 2
    free = rail.free_dofs
    position = np.full(rail.n_dof, -1)
    position[free] = np.arange(free.size)
    n_sec = rail.section.n_nodes
    loads = np.zeros((free.size, 2 * len(pads)))
    for k, x in enumerate(pads):
        layer = int(np.argmin(np.abs(rail.layer_x_m - x)))
        rows, weights = foot_patch_weights(rail.section, rail.layer_x_m, x, *PATCH_M)
        for column, (layers, nodes, w) in enumerate(((np.array([layer]), np.array([rail.section.points["foot"]]),
                                                      np.ones(1)), (rows[:, 0], rows[:, 1], weights))):
            target = position[3 * (layers * n_sec + nodes) + 2]
            assert np.all(target >= 0)
            np.add.at(loads[:, 2 * k + column], target, w / 2)
    factor = factorise(sp.triu(rail.stiffness - sigma * rail.mass, format="csr")[free][:, free])
    try:
        total = 2 * np.einsum("ip,ip->p", loads, factor.solve(loads))
    finally:
        factor.release()
    total = total.reshape(len(pads), 2).T
    omega2 = patch_basis.omega_rad_s ** 2 - sigma
    foot = patch_basis.node_sets["foot"]
    point = patch_basis.shapes[foot[[int(np.argmin(np.abs(patch_basis.coordinates[foot, 0] - x))) for x in pads]], 2]
    patch = patch_basis.shapes[np.concatenate([patch_basis.node_sets[f"pad_{k}"] for k in range(len(pads))]), 2]
    modal = np.stack([(point ** 2 / omega2).sum(1), (patch ** 2 / omega2).sum(1)])
    return total, total - modal


def receptance(basis, pad_rows, shares, pad_stiffness, damping_ratio, positions_m):
    """omega^2 |u_z / F_z| at the railhead at ``positions_m`` (load and response at one point), (n_f, n_x) m/s^2/N.

    Modal sum phi_c^T (diag(omega_r^2 + 2 i zeta omega_r omega - omega^2) + Phi_p^T diag(k_p shares) Phi_p)^-1 phi_c
    (as `cvts_mbs.solvers.frequency.RailReceptance`); ``pad_stiffness`` (n_f, n_rows) each row's pad stiffness."""
    head = basis.node_sets["railhead"]
    heads = basis.shapes[head[[int(np.argmin(np.abs(basis.coordinates[head, 0] - x))) for x in positions_m]], 2]
    pads = basis.shapes[pad_rows, 2]
    omega_r, omega = basis.omega_rad_s, 2 * np.pi * FREQ_HZ
    out = np.empty((FREQ_HZ.size, len(positions_m)))
    for i, w in enumerate(omega):
        dynamic = np.diag(omega_r ** 2 + 2j * damping_ratio * omega_r * w - w ** 2) + pads.T @ (
            (pad_stiffness[i] * shares)[:, None] * pads)
        out[i] = w ** 2 * np.abs(np.einsum("mp,mp->p", heads.T, np.linalg.solve(dynamic, heads.T.astype(complex))))
    return out


def band_peaks(acceleration):
    """{band: (n_x,) peak} of the acceleration receptance in each of `BANDS_HZ`, and the peak frequencies."""
    peaks, at = {}, {}
    for band, (lo, hi) in BANDS_HZ.items():
        inside = (FREQ_HZ >= lo) & (FREQ_HZ <= hi)
        peaks[band] = acceleration[inside].max(0)
        at[band] = FREQ_HZ[inside][acceleration[inside].argmax(0)]
    return peaks, at


def run(out):
    scenario = load_scenario("refined_300kmh")
    track = scenario.track
    pad_stiffness = track.pad.zener.complex_stiffness(FREQ_HZ)[:, 0]
    spacing = float(np.diff(track.pad_positions_m[:2])[0])
    positions = (1.5 * spacing, 2.0 * spacing)
    cases, spectra = [], {}
    for section_m, element_m in MESHES:
        patch, surface, point_rows, pads, seconds = study_rail(section_m, element_m, spacing, track.pad_length_m)
        total, residual = static_compliance(section_m, element_m, N_BAYS * spacing, pads, patch)
        started = time.perf_counter()
        surface_rows = np.concatenate([surface.node_sets[f"pad_{k}"] for k in range(N_PADS)])
        surface_shares = np.tile(surface.metadata["pad_layout"]["node_weights"], N_PADS)
        patch_rows = np.concatenate([patch.node_sets[f"pad_{k}"] for k in range(N_PADS)])
        ones, k = np.ones(N_PADS), pad_stiffness[:, None]
        variants = {"surface": (surface, surface_rows, surface_shares, np.repeat(k, surface_rows.size, 1)),
                    "point": (patch, point_rows, ones, np.repeat(k, N_PADS, 1)),
                    "patch": (patch, patch_rows, ones, np.repeat(k, N_PADS, 1)),
                    "point + static": (patch, point_rows, ones, k / (1 + k * residual[0])),
                    "patch + static": (patch, patch_rows, ones, k / (1 + k * residual[1])),
                    "surface, k per node": (surface, surface_rows, np.ones(surface_rows.size),
                                            np.repeat(k, surface_rows.size, 1))}
        acceleration = {name: receptance(basis, rows, shares, stiffness, track.rail_damping_ratio, positions)
                        for name, (basis, rows, shares, stiffness) in variants.items()}
        peaks = {name: band_peaks(value) for name, value in acceleration.items()}
        reference = peaks["surface"][0]
        k_1khz = float(np.real(track.pad.zener.complex_stiffness(np.array([1000.0]))[0, 0]))
        cases.append(dict(
            section_size_m=section_m, element_size_m=float(element_m),
            foot_node_spacing_m=foot_node_spacing(section_m),
            n_modes=int(patch.n_modes), n_free_dof=int(patch.metadata["n_free_dof"]), bases_s=seconds,
            n_surface_nodes_per_pad=int(surface.node_sets["pad_0"].size),
            receptance_s=time.perf_counter() - started,
            static_compliance_m_N=dict(point=total[0].tolist(), patch=total[1].tolist()),
            residual_flexibility_m_N=dict(point=residual[0].tolist(), patch=residual[1].tolist()),
            pad_stiffness_1khz_N_m=k_1khz,
            pad_softening_at_1khz=dict(point=float(np.mean(k_1khz * residual[0])),
                                       patch=float(np.mean(k_1khz * residual[1]))),
            peaks_m_s2_N={name: {band: value.tolist() for band, value in p[0].items()} for name, p in peaks.items()},
            peak_hz={name: {band: value.tolist() for band, value in p[1].items()} for name, p in peaks.items()},
            difference_from_surface={name: {band: (p[0][band] / reference[band] - 1).tolist() for band in BANDS_HZ}
                                     for name, p in peaks.items() if name != "surface"},
            k_per_node_from_point={band: (peaks["surface, k per node"][0][band] / peaks["point"][0][band] - 1).tolist()
                                   for band in BANDS_HZ}))
        spectra[section_m] = acceleration
        print(f"section {section_m * 1e3:.0f} mm: {patch.n_modes} modes, bases {seconds:.0f} s; "
              f"r point {residual[0].mean():.3g}, patch {residual[1].mean():.3g} m/N")
    summary = dict(rail="chn60", n_bays=N_BAYS, pad_spacing_m=spacing, pad_length_m=track.pad_length_m,
                   patch_m=list(PATCH_M), f_max_hz=F_MAX_HZ, pad_stations=PAD_STATIONS, positions_m=list(positions),
                   bands_hz={k: list(v) for k, v in BANDS_HZ.items()}, rail_damping_ratio=track.rail_damping_ratio,
                   cases=cases, fits=fits(cases))
    out.mkdir(parents=True, exist_ok=True)
    text = table(summary)
    (out / "table.md").write_text(text + "\n")
    (out / "study.json").write_text(json.dumps(summary, indent=2, default=float) + "\n")
    figure(summary, spectra, out / "receptance.png")
    print(text)
    write_report_sections(REPORT, report_section(text, summary, out))


def foot_node_spacing(section_m):
    """Smallest distance between foot-bottom nodes of the section mesh, m."""
    from cvts_mbs.modal import profiles

    section = profiles.section_mesh("chn60", section_m, half=True)
    return float(np.min(np.diff(np.sort(section.nodes[section.node_sets["foot_bottom"], 0]))))


def fits(cases):
    """How the static compliance C at the pad grows from mesh to mesh, per support, against the foot-bottom node
    spacing h (the mesh size at the pad): the increments, the increments per unit of log refinement (constant if
    C = a + b log(1 / h)) and the ratio of successive increments (< 1 and falling if C converges), with the ratios
    that C = a + b / h and C = a + b log(1 / h) would give (``increment_ratio_if``)."""
    h = np.array([c["foot_node_spacing_m"] for c in cases])
    out = {}
    for support in ("point", "patch"):
        compliance = np.array([np.mean(c["static_compliance_m_N"][support]) for c in cases])
        increments = compliance[1:] - compliance[:-1]
        out[support] = dict(compliance_m_N=compliance.tolist(), increments_m_N=increments.tolist(),
                            increment_per_log_refinement_m_N=(increments / np.log(h[:-1] / h[1:])).tolist(),
                            increment_ratio=(increments[1:] / increments[:-1]).tolist())
    inverse, logarithm = np.diff(1 / h), np.diff(np.log(1 / h))
    out["increment_ratio_if"] = {"1/h": (inverse[1:] / inverse[:-1]).tolist(),
                                 "log(1/h)": (logarithm[1:] / logarithm[:-1]).tolist()}
    return out


def table(summary):
    lines = ["| section mm | elements mm | modes | r point m/N | r patch m/N | k r point | k r patch | band | "
             "surface m/s²/N | point | patch | point + static | patch + static | surface, k per node |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for c in summary["cases"]:
        for band in BANDS_HZ:
            d = c["difference_from_surface"]
            pct = lambda name: "/".join(f"{100 * v:+.1f} %" for v in d[name][band])      # noqa: E731
            lines.append(f"| {c['section_size_m'] * 1e3:.0f} | {c['element_size_m'] * 1e3:.1f} | {c['n_modes']} | "
                         f"{np.mean(c['residual_flexibility_m_N']['point']):.3g} | "
                         f"{np.mean(c['residual_flexibility_m_N']['patch']):.3g} | "
                         f"{c['pad_softening_at_1khz']['point']:.3f} | {c['pad_softening_at_1khz']['patch']:.3f} | "
                         f"{band} | " + "/".join(f"{v:.3g}" for v in c["peaks_m_s2_N"]["surface"][band]) + " | "
                         + " | ".join(pct(name) for name in SUPPORTS[1:]) + " |")
    return "\n".join(lines)


def figure(summary, spectra, path):
    from cvts_mbs.plotting import pyplot, save_figure

    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    finest = summary["cases"][-1]["section_size_m"]
    for name, value in spectra[finest].items():
        axes[0].semilogy(FREQ_HZ, value[:, 0], label=name, lw=1.0, ls="--" if "static" in name else "-")
    for lo, hi in BANDS_HZ.values():
        axes[0].axvspan(lo, hi, color="0.9")
    axes[0].set(xlabel="frequency, Hz", ylabel="ω² |u/F| at midspan, m/s²/N",
                title=f"{finest * 1e3:.0f} mm section, rail on {N_PADS} pads")
    axes[0].legend(fontsize=8)
    h = [1e3 * c["section_size_m"] for c in summary["cases"]]
    for band, marker in zip(BANDS_HZ, "os"):
        for name, color in zip(SUPPORTS[1:5], ("C1", "C2", "C3", "C4")):
            differences = [100 * c["difference_from_surface"][name][band][0] for c in summary["cases"]]
            axes[1].plot(h, differences, marker=marker, color=color, ls="--" if "static" in name else "-",
                         label=f"{name}, {band}")
    axes[1].axhline(0.0, color="k", lw=0.5)
    axes[1].invert_xaxis()
    axes[1].set(xlabel="section size, mm (refined to the right)", ylabel="peak difference from surface, % (midspan)",
                title="point / patch against surface support")
    axes[1].legend(fontsize=7)
    save_figure(fig, path)


def report_section(text, summary, folder):
    rel = Path(folder).resolve().relative_to(REPORT.parent)
    cases = summary["cases"]
    sizes = ", ".join(f"{1e3 * c['section_size_m']:g}" for c in cases)
    spacing = ", ".join(f"{1e3 * c['foot_node_spacing_m']:.1f}" for c in cases)

    def span(name, band, at=0):
        values = [100 * c["difference_from_surface"][name][band][at] for c in cases]
        return f"{values[0]:+.1f} % ... {values[-1]:+.1f} %"

    def residuals(support):
        return ", ".join(f"{np.mean(c['residual_flexibility_m_N'][support]):.3g}" for c in cases)

    def softening(support):
        return ", ".join(f"{100 * c['pad_softening_at_1khz'][support]:.1f}" for c in cases)

    fit = summary["fits"]
    low, high = BANDS_HZ
    return f"""{REPORT_HEADING}

`validation/point_support.py`: a pinned CHN60 rail of {summary['n_bays']} bays on 3 of the track file's pads (FD
Zener, {summary['pad_length_m']:g} m long, {summary['pad_spacing_m']:g} m apart, at the inner bay ends; the pinned
ends at the outer ones, so that the pinned-pinned mode of the periodic track is a mode of the rail), half-section FE
basis to {summary['f_max_hz']:g} Hz, modal damping {summary['rail_damping_ratio']:g}, four meshes (section
{sizes} mm; foot-bottom node spacing {spacing} mm; the element length along the rail refined with them). Supports:
surface (5 stations x the foot-bottom line, each node its share of the pad, as the coupled model), point (one
spring on the foot-bottom centre node), patch (one spring on the mean displacement of a uniform pressure on
{1e3 * summary['patch_m'][0]:g} x {1e3 * summary['patch_m'][1]:g} mm of the foot bottom), each of the last two also
with its static correction (+ static: the residual flexibility r of the modes above f_max at the pad in series
with the pad, k / (1 + k r)), and surface with the whole pad stiffness on every node (Eq. 31-32 without the
division by N_face). Cells: the peak of the acceleration receptance at the railhead in the paper's bands, at
midspan between two pads / above a pad, and each support's difference from surface support there; k r at the pad's
storage stiffness at 1 kHz. Point-node support equals a spring on that node's modal displacement, and the patch a
spring on its weighted nodes, to 1e-8 against the unsplit FE model with the springs assembled
(tests/test_fe3d_support.py).

{text}

![receptance and peak differences]({rel}/receptance.png)

- As the coupled model uses it (modes to f_max, no static correction at the pads), point support changes the peak
  by {span('point', low)} ({low}, midspan) and {span('point', high)} ({high}) from the coarsest to the finest
  mesh; the patch gives the same to 0.1 %. The truncated modes are smooth and converge with the mesh, so a
  point node's modal row converges too: the truncated model cannot show the point's singularity, and its
  point/surface difference stays at the waveguide rail's size (+0.7 % / +3.3 %).
- The singularity is in the modes left out. The point's residual flexibility r grows with every refinement
  ({residuals('point')} m/N; the exact static compliance of the unreduced model grows by
  {", ".join(f"{v:.3g}" for v in fit['point']['increments_m_N'])} m/N from mesh to mesh, the increments not
  falling off): a point force on a 3D solid has u ~ F / (E r), a node's compliance grows like 1 / h as the mesh
  size h shrinks in all three directions (like log(1 / h) only for a line load in 2D); the meshes here do not
  refine in proportion (section and element length in different ratios), so no exponent is fitted. It softens the
  pad by k r = {softening('point')} %, without bound. The patch's r converges ({residuals('patch')} m/N,
  k r = {softening('patch')} %). So the point support's local effect is a mesh artefact; in these peaks it
  stays small even with the static correction ({span('point + static', low)}, {span('point + static', high)}),
  because the pinned-pinned mode has its nodes at the supports, where the pads' stiffness hardly enters.
- Neither point nor patch support reproduces the paper's > 41 % / > 44 %. Differences of that size need a pad of
  another total stiffness: surface support with the whole pad stiffness on each of its N_face nodes (Eq. 31-32
  without the division by N_face; N_face = {", ".join(str(c['n_surface_nodes_per_pad']) for c in cases)} here)
  changes the band maxima against point support by
  {", ".join(f"{100 * c['k_per_node_from_point'][low][0]:+.0f}" for c in cases)} % ({low}) and
  {", ".join(f"{100 * c['k_per_node_from_point'][high][0]:+.0f}" for c in cases)} % ({high}), midspan: of the
  paper's size at the finer meshes and growing with the mesh, as the total pad stiffness N_face k does, so an
  artefact too; and not as a changed peak: it clamps the rail at the pads and the pinned-pinned peak leaves the
  band (figure, brown). With the pad law divided as Eq. 31-32 state, no support choice on the FE rail comes near
  the paper's numbers; the one effect that separates a point node from a surface (its local compliance) has no
  converged value and is small at these peaks.
"""


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parent / "output" / "point_support")
    run(parser.parse_args().out)


if __name__ == "__main__":
    main()
