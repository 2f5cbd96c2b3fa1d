"""The run form reads its defaults from the service, and the Simulation panel sets the simulated
rig: what the page sends is what the run stores (its RunConfig), in a real browser."""

from __future__ import annotations

import re
from typing import Any

import pytest
from harness import Service
from playwright.sync_api import expect

# A browser test (make test runs them after the parallel part, two at a time beside each
# other only): the browser renders in software and the waits are bounded in wall time (a
# message within 5 s), which beside the CPU-bound parallel part (-n 3) failed twice on a fresh
# clone; nothing here measures time, so a second browser test beside it is not a fault.
pytestmark = pytest.mark.browser


def started_run(page: Any, server: Service) -> dict[str, Any]:
    # the message follows the run to its end: a short simulated run may already be "completed"
    shown = re.compile(r"Run #\d+ (started|completed)")
    expect(page.locator("#run-message")).to_contain_text(shown)
    run_id = int(re.search(r"#(\d+)", page.locator("#run-message").inner_text()).group(1))
    return server.wait_run(run_id)


def test_the_form_shows_the_services_objects_and_defaults(page: Any, server: Service) -> None:
    objects = server.get("/api/objects")["data"]
    defaults = server.get("/api/config/defaults")
    options = page.locator("#run-object option")
    expect(options).to_have_count(sum(o["usable"] for o in objects))
    assert options.evaluate_all("os => os.map(o => o.value)") == [
        o["name"] for o in objects if o["usable"]
    ]
    expect(page.locator("#run-object")).to_have_value("gelatin-round")
    page.click("#sim-panel summary")
    sim = defaults["modes"]["custom"]["simulation"]
    expect(page.locator("#sim-seed")).to_have_value(str(sim["seed"]))
    noise_mn = sim["options"]["force_noise_n"] * 1e3
    assert float(page.locator("#sim-force-noise").input_value()) == noise_mn
    top = defaults["limits"]["simulation_options"]["force_noise_n"]["maximum"] * 1e3
    assert float(page.locator("#sim-force-noise").get_attribute("max")) == top
    wave = defaults["modes"]["custom"]["trajectory"]
    amplitude = float(page.locator("#traj-amplitude").get_attribute("placeholder"))
    assert abs(amplitude - wave["amplitude_m"] * 1e3) < 1e-3


def test_the_simulation_panel_sets_the_run(page: Any, server: Service) -> None:
    page.click("#sim-panel summary")
    page.fill("#sim-seed", "42")
    page.fill("#sim-force-noise", "10")
    page.fill("#sim-delay", "2")
    page.select_option("#sim-valve", "pwm")
    page.fill("#sim-coulomb", "0.02")
    page.fill("#sim-stiction", "0.03")
    page.fill("#run-duration", "3")
    page.uncheck("#run-realtime")
    page.click("#btn-start")
    run = started_run(page, server)
    assert run["status"] == "completed", run["reason"]
    sim = run["config"]["simulation"]
    assert sim["seed"] == 42
    options = sim["options"]
    assert options["force_noise_n"] == 0.01 and options["delay_steps"] == 2
    assert options["valve"]["model"] == "pwm"
    assert options["coulomb_n"] == 0.02 and options["stiction_n"] == 0.03
    # untouched fields keep the service's defaults exactly (they were not sent)
    base = server.get("/api/config/defaults")["modes"]["custom"]["simulation"]["options"]
    assert options["disp_noise_m"] == base["disp_noise_m"]
    assert options["perturbation"] == base["perturbation"]


def test_a_value_outside_its_limits_is_refused_next_to_the_form(page: Any, server: Service) -> None:
    page.click("#sim-panel summary")
    page.fill("#sim-force-noise", "5000")
    page.click("#btn-start")
    message = page.locator("#run-message")
    expect(message).to_contain_text("Force noise (mN): must be between 0 and 1000 mN")
    assert server.idle()
    page.click("#sim-reset")
    expect(page.locator("#sim-force-noise")).to_have_value("2")
