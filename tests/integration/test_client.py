"""antrum.client against the real service (`antrum serve` and its worker, tests/support/harness):
every method of Client, and of AsyncClient awaited, on runs, samples, exports, live changes, the
stream, protocols and a hold's continue, compare, e-stop, studies, profiles and the twin; a
refused request, a run already live, a wrong token and a connection lost mid-wait; and the
app in this process (from_app)."""

from __future__ import annotations

import asyncio
import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pandas as pd
import pytest

from antrum.client import (
    AsyncClient,
    AuthFailed,
    Client,
    Conflict,
    NotFound,
    RequestRefused,
    RunAlreadyLive,
    RunHandle,
    ServiceUnreachable,
)
from backend.api.public import EstopPublic, RunPublic
from backend.storage.exports import COLUMNS

if TYPE_CHECKING:
    from harness import Service, ServiceFactory

QUICK = {"object": "gelatin-round", "duration_s": 20.0, "realtime": False}
HOLD = {
    "name": "client hold",
    "steps": [
        {"kind": "wave", "name": "before", "duration_s": 1.0, "frequency_hz": 0.5},
        {
            "kind": "hold",
            "name": "sample",
            "until_continue": True,
            "timeout_s": 30.0,
            "expected_s": 2.0,
        },
        {"kind": "wave", "name": "after", "duration_s": 1.0, "frequency_hz": 0.5},
    ],
}


@pytest.fixture(scope="module")
def lab(service: Service) -> Any:
    with Client(service.url) as client:
        yield client


@pytest.fixture(scope="module")
def pair(lab: Client) -> tuple[RunHandle, RunHandle]:
    """Round gelatin with admittance off, then on: ended."""
    off = lab.start(**QUICK, admittance="off", name="off")
    off.wait(progress=False)
    on = lab.start(**QUICK, admittance="on", name="on")
    on.wait(progress=False)
    return off, on


def wait_waiting(lab: Client, run_id: int) -> None:
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        loop = lab.status().loop
        step = loop.get("protocol") if loop.get("run_id") == run_id else None
        if step and step.get("waiting"):
            return
        time.sleep(0.05)
    raise AssertionError("the run never waited for the operator")


def test_a_run_its_samples_exports_events_and_metrics(
    lab: Client, pair: tuple[RunHandle, RunHandle], tmp_path: Path, capsys: Any
) -> None:
    off, on = pair
    assert off.info.status == on.info.status == "completed"
    assert isinstance(off.info, RunPublic) and off.info.config["admittance"]["enabled"] is False
    frame = off.samples()
    assert list(frame.columns) == COLUMNS and len(frame) == off.info.n_samples == 360
    assert frame["step"].tolist() == list(range(360))
    parquet = off.export(tmp_path / "run.parquet")
    csv = off.export(tmp_path / "run.csv")
    assert parquet.run_status == "completed" and not parquet.partial
    pd.testing.assert_frame_equal(pd.read_parquet(parquet.path), frame)
    pd.testing.assert_frame_equal(pd.read_csv(csv.path, dtype=float), frame.astype(float))
    window = off.samples(t0=5.0, t1=6.0)
    assert window["t_s"].between(5.0, 6.0).all() and len(window) == 19
    pd.testing.assert_frame_equal(off.samples(t0=5.0, t1=6.0, wire="json"), window)
    assert len(off.arrow(t0=7.0, t1=6.0)) == 0
    kinds = [e.kind for e in off.events()]
    assert "check" in kinds
    metrics = off.metrics()
    assert metrics["mean_force_n"] > 0.05
    steps = off.metrics(by_step=True)
    assert len(steps) == 1 and steps.attrs["force_threshold_n"] == metrics["force_threshold_n"]
    assert off.refresh().id == off.id and lab.run(off.id).info.id == off.id
    # wait draws its bar (tqdm on stderr) of the steps done
    again = lab.start(object="none", duration_s=2.0, realtime=False)
    again.wait(progress=True)
    assert "run " + str(again.id) in capsys.readouterr().err


def test_runs_list_compare_replay_and_delete(
    lab: Client, pair: tuple[RunHandle, RunHandle]
) -> None:
    off, on = pair
    runs = lab.runs.list(object="gelatin-round", status="completed")
    assert {off.id, on.id} <= set(runs["id"]) and "metric_mean_force_n" in runs
    assert len(lab.runs.list(limit=1)) == 1
    assert {r.id for r in lab.runs.public(mode="custom")} >= {off.id, on.id}
    table = lab.compare(off, on)
    assert table.loc["mean_force_n", "change_pct"] < -5  # admittance yields
    assert table.columns[0].endswith("admittance off") and "paper_change_pct" in table
    assert lab.comparison(off.id, on.id).baseline == off.id
    replay = on.replay(name="again")
    replay.wait(progress=False)
    assert replay.info.source_run_id == on.id and replay.difference()["identical"]
    replay.delete()
    with pytest.raises(NotFound, match=f"run {replay.id} not found"):
        lab.run(replay.id)


def test_live_changes_the_stream_a_run_already_live_and_the_estop(lab: Client) -> None:
    run = lab.start(object="gelatin-round", duration_s=30.0, realtime=True, rate_hz=25.0)
    try:
        with pytest.raises(RunAlreadyLive, match=f"run {run.id} is live"):
            lab.start(**QUICK)
        seen = []
        for sample in lab.live(run, timeout=10):
            seen.append(sample)
            if len(seen) == 5:
                applied = run.set_gains(stiffness_n_per_m=600.0, ramp_s=0.2)
                assert applied.gains["stiffness_n_per_m"] == 600.0
                mode = run.set_mode("postprandial")
                assert mode.mode == "postprandial" and mode.admittance_enabled
            if len(seen) == 30:
                break
        steps = [s.step for s in seen]
        assert steps == sorted(steps) and len(set(steps)) == 30 and len(seen[0].force_n) == 5
        result = lab.estop()
        assert isinstance(result, EstopPublic) and result.aborted_run_id == run.id
        assert result.vent_confirmed and result.outcome == "vented"
        assert run.wait(timeout=10, progress=False).status == "aborted"
        kinds = {e.kind for e in run.events()}
        assert {"gains", "mode", "estop"} <= kinds or {"gain", "mode", "estop"} <= kinds
        with pytest.raises(Conflict, match="not live"):
            run.set_gains(mass_kg=5.0)
    finally:
        if run.refresh().status != "aborted":
            run.stop()


def test_refusals_say_what_is_wrong(lab: Client, pair: tuple[RunHandle, RunHandle]) -> None:
    with pytest.raises(RequestRefused) as info:
        lab.start(duration_s=-1.0, admittance="maybe")
    said = str(info.value)
    assert "duration_s: Input should be greater than 0" in said and "admittance:" in said
    assert {tuple(e["loc"]) for e in info.value.errors} >= {("body", "duration_s")}
    with pytest.raises(NotFound):
        lab.run(999_999)
    with pytest.raises(Conflict, match="replays no run"):
        pair[0].difference()


def test_protocols_and_a_holds_continue(lab: Client) -> None:
    listed = lab.protocols.list()
    assert "mmc" in set(listed["name"]) and set(listed["kind"]) >= {"preset"}
    saved = lab.protocols.save(HOLD)
    assert saved.version == 1 and lab.protocols.get(saved.id).name == "client hold"
    preview = lab.protocols.preview("mmc-demo", points=500)
    assert len(preview) <= 500 and preview["ref_max_m_0"].max() > 0.01
    assert len(lab.protocols.preview(HOLD, points=100)) <= 100
    with pytest.raises(RequestRefused, match="steps"):
        lab.protocols.save({"name": "empty", "steps": []})
    run = lab.start(protocol=saved.id, rate_hz=25.0, realtime=True)
    with pytest.raises(Conflict, match="not waiting"):
        run.continue_hold("ana")
    wait_waiting(lab, run.id)
    continued = run.continue_hold("ana")
    assert continued.continued == "sample" and continued.index == 1
    assert run.wait(timeout=20, progress=False).status == "completed"
    assert [e.data["operator"] for e in run.events() if e.kind == "continue"] == ["ana"]
    lab.protocols.delete(saved.id)
    with pytest.raises(NotFound):
        lab.protocols.get(saved.id)


def test_profiles_identify_and_the_twin_overlay(lab: Client) -> None:
    run = lab.start(mode="identify", object="none", rate_hz=100.0, duration_s=12.0, realtime=False)
    run.wait(progress=False)
    profile = lab.profiles.identify(run, name="client", progress=False)
    assert profile.source_run_id == run.id and profile.rate_hz == 100.0
    assert lab.profiles.get(profile.id).name == "client"
    assert profile.id in {p.id for p in lab.profiles.list()}
    assert lab.profiles.compare(profile.id)
    overlay = run.twin(profile.id)
    assert {"t_s", "disp_m_measured_0", "disp_m_simulated_4"} <= set(overlay.columns)
    assert overlay.attrs["nrmse"]["disp_m"][0] < 0.1
    lab.profiles.delete(profile.id)


def test_a_study_waits_with_progress_its_points_front_and_apply(lab: Client) -> None:
    spec = {
        "name": "client study",
        "space": {"stiffness_n_per_m": {"values": [600, 1500]}},
        "objects": ["gelatin-round"],
        "base": {"duration_s": 20, "rate_hz": 18},
    }
    estimate = lab.studies.estimate(spec)
    assert estimate.n_points == 3 and estimate.fits
    study = lab.studies.start(spec)
    seen: list[tuple[float, float]] = []
    done = study.wait(timeout=120, progress=lambda d, t: seen.append((d, t)))
    assert done.status == "completed" and seen[-1] == (3, 3)
    points = study.points()
    assert len(points) == 3 and "mean_force_change_pct" in points
    study.refresh()
    front = study.front()
    assert front["recommended"].sum() == 1
    with pytest.raises(Conflict, match="no run is live"):
        study.apply()
    run = lab.start(object="gelatin-round", duration_s=30.0, realtime=True)
    try:
        applied = study.apply()
        assert applied.run_id == run.id and applied.candidate == int(
            front.index[front.recommended][0]
        )
    finally:
        run.stop()
    assert study.id in set(lab.studies.list()["id"])
    point_run = study.run_of_point(0)
    assert point_run.info.status == "completed"


def test_the_async_client_has_the_same_methods(
    service: Service, pair: tuple[RunHandle, RunHandle], tmp_path: Path
) -> None:
    off, on = pair

    async def main() -> None:
        async with AsyncClient(service.url) as lab:
            assert (await lab.version()).matches and (await lab.status()).worker_alive
            run = await lab.start(object="gelatin-round", duration_s=3.0, rate_hz=25.0)
            with pytest.raises(RunAlreadyLive):
                await lab.start(**QUICK)
            seen = [s async for s in lab.live(run, timeout=10)]
            assert len(seen) > 10 and seen[-1].run_id == run.id
            ended = await run.wait(timeout=20, progress=False)
            assert ended.status == "completed"
            frame = await run.samples()
            assert len(frame) == ended.n_samples == 75
            exported = await run.export(tmp_path / "async.parquet")
            pd.testing.assert_frame_equal(pd.read_parquet(exported.path), frame)
            assert next(e.kind for e in await run.events()) == "check"
            assert "unavailable" in await run.metrics()  # 3 s: shorter than two cycles
            table = await lab.compare(off.id, on.id)
            assert table.loc["mean_force_n", "change_pct"] < -5
            assert len(await lab.runs.list(object="gelatin-round")) >= 3
            live = await lab.start(object="none", duration_s=30.0, realtime=True)
            await asyncio.sleep(0.3)
            assert (await live.set_gains(mass_kg=8.0)).gains["mass_kg"] == 8.0
            assert (await live.set_mode("fasting")).mode == "fasting"
            result = await lab.estop()
            assert result.aborted_run_id == live.id and result.vent_confirmed
            assert (await live.wait(timeout=10, progress=False)).status == "aborted"
            with pytest.raises(RequestRefused, match="duration_s"):
                await lab.start(duration_s=-1)
            assert not (await lab.protocols.list()).empty
            assert len(await (await lab.run(off.id)).arrow(t0=1, t1=2)) == 19

    asyncio.run(main())


@pytest.mark.alone
def test_a_wrong_token_and_a_connection_lost_mid_wait(service_factory: ServiceFactory) -> None:
    """A secured service: a wrong token is refused by name; then the service dies while a
    wait follows a run, and the wait says so (after its bounded retries) instead of hanging.
    Alone: the give-up is bounded in wall time."""
    secured = service_factory(env={"ANTRUM_API_TOKEN": "right-token"})
    with Client(secured.url, token="wrong-token") as wrong, pytest.raises(AuthFailed) as info:
        wrong.status()
    assert info.value.status == 401 and "ANTRUM_API_TOKEN" in str(info.value)
    lab = Client(secured.url, token="right-token")
    assert lab.status().settings["auth"] is True
    short = lab.start(object="none", duration_s=1.0, realtime=False)
    assert short.wait(progress=False).status == "completed"
    assert len(list(lab.live(short))) == 0  # ended: nothing more comes
    run = lab.start(object="none", duration_s=60.0, realtime=True)
    failures: list[BaseException] = []

    def waiting() -> None:
        try:
            run.wait(timeout=60, progress=False)
        except BaseException as exc:  # the test's assertion, below
            failures.append(exc)

    thread = threading.Thread(target=waiting)
    thread.start()
    time.sleep(0.5)
    secured.kill()
    thread.join(timeout=30)
    assert not thread.is_alive(), "the wait did not give up"
    (failure,) = failures
    assert isinstance(failure, ServiceUnreachable)
    assert f"lost the service while waiting for run {run.id}" in str(failure)
    lab.close()


def test_the_app_in_this_process(tmp_path: Path) -> None:
    from backend.api.main import create_app
    from backend.settings import Settings

    def app() -> Any:
        url = f"sqlite:///{tmp_path / f'inproc-{time.monotonic_ns()}.db'}"
        return create_app(Settings(database_url=url, viser_port=0))

    with Client.from_app(app()) as lab:
        run = lab.start(object="gelatin-round", duration_s=2.0, rate_hz=25.0, realtime=True)
        assert len(list(lab.live(run, timeout=10))) > 10
        assert run.wait(timeout=10, progress=False).status == "completed"
        assert len(run.samples()) == 50

    async def main() -> None:
        lab = await AsyncClient.from_app(app())
        try:
            run = await lab.start(object="none", duration_s=2.0, rate_hz=25.0, realtime=True)
            assert len([s async for s in lab.live(run, timeout=10)]) > 10
            assert (await run.wait(timeout=10, progress=False)).status == "completed"
        finally:
            await lab.aclose()

    asyncio.run(main())
