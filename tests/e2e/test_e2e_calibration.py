"""Calibration in the browser: upload a CSV of synthetic three-phase compression data, fit it,
see the data with the four models and their R²; a malformed CSV shows the server's message."""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from e2e_support import SCREENSHOTS, PageErrors
from harness import Service
from playwright.sync_api import expect

# A browser test (make test runs them after the parallel part, two at a time beside each
# other only): the browser renders in software and the waits are bounded in wall time (a
# message within 5 s), which beside the CPU-bound parallel part (-n 3) failed twice on a fresh
# clone; nothing here measures time, so a second browser test beside it is not a fault.
pytestmark = pytest.mark.browser

MODELS = ("three_phase", "piecewise_linear", "power_law", "linear")


def three_phase_force(delta_m: np.ndarray) -> np.ndarray:
    """model.md §3 written out here (independent of controller.contact.model), round-gelatin values:
    Hertz k_H δ^1.5, then the exponential GW phase, then k_P δ^n continuous at δ2, blended by
    logistic weights of width w."""
    k_h, d1, c_gw, sigma, d2, n, w = 4200.0, 1.0e-3, 1.0, 5e-3, 4.0e-3, 3.0, 1e-4
    f1 = k_h * delta_m**1.5
    f2 = k_h * d1**1.5 + c_gw * np.expm1((delta_m - d1) / sigma)
    k_p = (k_h * d1**1.5 + c_gw * math.expm1((d2 - d1) / sigma)) / d2**n
    f3 = k_p * delta_m**n
    s1 = 1.0 / (1.0 + np.exp(-(delta_m - d1) / w))
    s2 = 1.0 / (1.0 + np.exp(-(delta_m - d2) / w))
    return (1 - s1) * f1 + s1 * (1 - s2) * f2 + s1 * s2 * f3


def write_csv(path: Path, seed: int = 7) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    delta_m = np.linspace(0.02e-3, 6.0e-3, 300)
    force_n = three_phase_force(delta_m) * (1 + 0.01 * rng.standard_normal(delta_m.size))
    rows = zip(delta_m, force_n, strict=True)
    lines = ["delta_mm,force_n"] + [f"{d * 1e3:.6f},{f:.6g}" for d, f in rows]
    path.write_text("\n".join(lines) + "\n")
    return delta_m, force_n


def test_fit_an_uploaded_csv_and_see_the_four_models(
    page: Any, server: Service, tmp_path: Path
) -> None:
    csv_path = tmp_path / "compression.csv"
    write_csv(csv_path)
    page.click("nav a[data-view='calibration']")
    page.fill("#calib-name", "e2e synthetic gelatin")
    page.check("#calib-src-file")
    page.set_input_files("#calib-file", str(csv_path))
    page.click("#btn-fit")
    expect(page.locator("#calib-message")).to_contain_text("Stored as calibration #")
    stored = server.get("/api/calibrations")[0]
    assert stored["name"] == "e2e synthetic gelatin" and stored["n_points"] > 0

    rows = page.locator("#calib-r2 tbody tr")
    expect(rows).to_have_count(4)
    shown = {}
    for model in MODELS:
        text = page.locator(f"#calib-r2 tr[data-model='{model}'] td").inner_text()
        shown[model] = float(text)
        assert math.isclose(shown[model], stored["r2"][model], abs_tol=1e-4), model
    # on three-phase data the three-phase model explains it best (model.md's expected ranking)
    assert shown["three_phase"] > 0.99
    assert shown["three_phase"] == max(shown.values())
    assert shown["linear"] == min(shown.values())

    # the plot: the data points and the four model curves on one axis
    plot = page.locator("#calib-plot figure")
    expect(plot).to_have_count(1)
    assert int(plot.get_attribute("data-points")) >= len(stored["curve"]["data"]["delta_m"])
    legend = plot.locator(".u-legend")
    for label in ("data", "three-phase", "piecewise-linear", "power law", "linear"):
        expect(legend).to_contain_text(label)
    # the title counts the samples fitted, as the list does; an upload has no contact point
    expect(plot.locator(".plot-title")).to_contain_text(f"{stored['n_points']} samples fitted")
    expect(page.locator("#calib-params tr[data-param='x_c']")).to_have_count(0)
    expect(page.locator("#calib-params tr[data-param='placement']")).to_have_count(1)
    expect(page.locator(f"#calib-list tr[data-calibration='{stored['id']}']")).to_be_visible()

    # the fit is now an object for a simulated run
    page.click("nav a[data-view='dashboard']")
    option = page.locator(f"#run-object option[value='calibration:{stored['id']}']")
    expect(option).to_have_count(1)


def test_malformed_csv_shows_the_servers_message(
    page: Any, server: Service, page_errors: PageErrors, tmp_path: Path
) -> None:
    page_errors.expect_http(422, r"/api/calibrations$")
    bad = tmp_path / "bad.csv"
    bad.write_text("delta_mm,force_n\n0.1,0.01\n0.2,lots\n")
    page.click("nav a[data-view='calibration']")
    page.set_input_files("#calib-file", str(bad))
    # an empty name: refused next to its field in plain words (not "422: name: String should ...")
    page.fill("#calib-name", "")
    page.click("#btn-fit")
    expect(page.locator("#calib-name-error")).to_have_text("is required")
    expect(page.locator("#calib-message")).to_have_text("Not fitted: Name: is required")
    page.fill("#calib-name", "e2e bad")
    page.click("#btn-fit")
    expect(page.locator("#calib-name-error")).to_have_count(0)
    files = {"file": ("bad.csv", bad.read_bytes(), "text/csv")}
    response = server.client.post("/api/calibrations", data={"name": "x"}, files=files)
    assert response.status_code == 422
    (item,) = response.json()["detail"]
    assert item["loc"] == ["body", "file"]
    # the server's words (no exception name), next to the file field and in the message
    words = item["msg"]
    expect(page.locator("#calib-file-error")).to_have_text(words)
    expect(page.locator("#calib-file")).to_have_attribute("aria-invalid", "true")
    message = page.locator("#calib-message")
    expect(message).to_contain_text(f"CSV file: {words}")
    expect(message).to_have_attribute("title", f"422: file: {words}")
    assert all(c["name"] != "e2e bad" for c in server.get("/api/calibrations"))


def test_fit_the_loading_samples_of_a_run(page: Any, server: Service) -> None:
    body = {"name": "e2e to fit", "object": "gelatin-round", "duration_s": 25, "realtime": False}
    run = server.wait_run(server.start_run(**body)["id"])
    page.click("nav a[data-view='calibration']")
    expect(page.locator(f"#calib-run option[value='{run['id']}']")).to_have_count(1)
    page.fill("#calib-name", "e2e from a run")
    page.check("#calib-src-run")
    page.select_option("#calib-run", str(run["id"]))
    page.click("#btn-fit")
    expect(page.locator("#calib-message")).to_contain_text("Stored as calibration #")
    stored = next(c for c in server.get("/api/calibrations") if c["name"] == "e2e from a run")
    assert stored["source"] == f"run:{run['id']}"
    expect(page.locator("#calib-r2 tbody tr")).to_have_count(4)
    for model in MODELS:
        text = page.locator(f"#calib-r2 tr[data-model='{model}'] td").inner_text()
        assert math.isclose(float(text), stored["r2"][model], abs_tol=1e-4), model
    # the estimated contact points are shown in mm (round gelatin: x_c = 14.75 mm)
    contact = page.locator("#calib-params tr[data-param='x_c'] td.num").inner_text()
    shown_mm = [float(v) for v in contact.split(",")]
    pairs = zip(shown_mm, stored["contact_m"], strict=True)
    assert all(math.isclose(s, c * 1e3, rel_tol=1e-3) for s, c in pairs), shown_mm
    assert all(10.0 < s < 20.0 for s in shown_mm), shown_mm


#: Every box in the calibration form that sticks out of the form's card (a long run name in
#: the run list once pushed its fieldset, file input, select and labels past the card's edge).
OUTSIDE_JS = """() => {
  const card = document.getElementById('calib-form').getBoundingClientRect();
  return [...document.querySelectorAll('#calib-form *')]
    .filter((e) => e.getClientRects().length)
    .map((e) => [e.id || e.tagName + (e.textContent || '').slice(0, 24), e.getBoundingClientRect()])
    .filter(([, r]) => r.left < card.left - 0.5 || r.right > card.right + 0.5)
    .map(([name, r]) => `${name}: ${Math.round(r.left)}..${Math.round(r.right)}`);
}"""


def test_the_form_fits_its_card_at_1440_and_says_what_each_source_fits(
    page: Any, server: Service
) -> None:
    name = "round gelatin, admittance on, stiffness sweep point 3 of 8 after recalibration"
    body = {"name": name, "object": "gelatin-round", "duration_s": 12, "realtime": False}
    run = server.wait_run(server.start_run(**body)["id"])
    page.set_viewport_size({"width": 1440, "height": 900})
    page.click("nav a[data-view='calibration']")
    expect(page.locator(f"#calib-run option[value='{run['id']}']")).to_have_count(1)
    page.select_option("#calib-run", str(run["id"]))
    assert page.evaluate(OUTSIDE_JS) == []
    form = page.locator("#calib-form")
    # the CSV's columns in full, and what a run's fit takes from the run
    expect(form).to_contain_text("delta_mm,force_n")
    expect(form).to_contain_text("delta_m,force_n")
    expect(form).not_to_contain_text("Loading samples of a run")
    run_source = page.locator(".calib-source[data-source='run']")
    expect(run_source).to_contain_text("while it pressed into the object")
    expect(page.locator("#calib-contact")).to_have_attribute("placeholder", re.compile("onset"))
    # choosing a run chose the run as the source
    expect(page.locator("#calib-src-run")).to_be_checked()
    form.screenshot(path=str(SCREENSHOTS / "calibration_form_1440x900.png"))
