"""The Embedding UI on real capture: Discover clips on an SNU take with the shipped model
(markers + list = the engine's discover output, confidence and runner-up), one-click review
(accept, runner-up, reject) and Add to library (exactly those clips with event frames from
the motion, no duplicates on a second press, undo), Train embedding in background on a tiny
SNU subset plus library segments, a CMU take refused, and discovery with torch blocked
(numpy inference; only training asks for torch).
"""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

import bpy
import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]




@pytest.fixture(autouse=True)
def _extension_enabled(addon):
    """Every test here needs the extension (Scene.motion_grammar_embedding, the operators)."""
    yield


def _emb():
    return bpy.context.scene.motion_grammar_embedding


def _lib():
    return bpy.context.scene.motion_grammar_library


@pytest.fixture(scope="session")
def snu_take(shared_mocap) -> Path:
    return shared_mocap / "snu_basketball" / "motion" / "s_003_1_1.bvh"


@pytest.fixture(scope="session")
def ops(mg):
    return mg("operators.embedding_ops")


@pytest.fixture(scope="session")
def jobs(mg):
    return mg("blender_io.embedding_job")


@pytest.fixture(scope="session")
def engine_proposals(snu_take, mg) -> list[dict]:
    """The engine's discover output for the SNU take with the shipped model (numpy)."""
    discover = mg("motion_grammar_addon.embedding.discover")
    return [c.to_json() | {"confidence": c.confidence, "second_confidence":
                           c.second_confidence} for c in discover.propose_clips(snu_take).clips]


def _show(ops, mg, snu_take, proposals: list[dict]):
    """Discover through the operator (the same engine path as ``engine_proposals``)."""
    assert bpy.ops.motion_grammar.discover_clips(filepath=str(snu_take)) == {'FINISHED'}
    assert len(_emb().proposals) == len(proposals)


def _markers():
    return sorted((m.frame, m.name) for m in bpy.context.scene.timeline_markers)


# ------------------------------------------------------------------ discover
def test_discover_shows_the_engines_clips_as_markers_and_list(snu_take, engine_proposals, ops):
    assert len(engine_proposals) >= 5
    assert bpy.ops.motion_grammar.discover_clips(filepath=str(snu_take)) == {'FINISHED'}
    props = _emb()
    items = [(i.start, i.end, i.terminal, round(i.confidence, 4), i.second,
              round(i.second_confidence, 4)) for i in props.proposals]
    assert items == [(p["start"], p["end"], p["terminal"], round(p["confidence"], 4),
                      p["second"], round(p["second_confidence"], 4)) for p in engine_proposals]
    assert all(i.second != i.terminal and 0 < i.second_confidence < 1
               for i in props.proposals)
    assert all(i.state == 'PENDING' and i.proposed == i.terminal for i in props.proposals)
    expected = sorted((1 + p["start"], f"{p['terminal']} {p['confidence']:.2f}")
                      for p in engine_proposals)
    assert _markers() == expected
    # the take is an armature with its action over the whole file, source path recorded
    take = props.take_object
    assert take is not None and take.type == 'ARMATURE'
    assert ops.take_source(take) == str(snu_take)
    action = take.animation_data.action
    assert tuple(round(v) for v in action.frame_range) == (1, 797)
    assert (bpy.context.scene.frame_start, bpy.context.scene.frame_end) == (1, 797)
    # again on the active take: same armature, markers replaced, not doubled
    objects = len(bpy.data.objects)
    bpy.context.view_layer.objects.active = take
    assert bpy.ops.motion_grammar.discover_clips('EXEC_DEFAULT', use_active=True) == {'FINISHED'}
    assert len(bpy.data.objects) == objects
    assert _markers() == expected
    # another take browsed later does not stick: the active take is the one discovered
    other = snu_take.with_name("s_003_2_1.bvh")
    assert bpy.ops.motion_grammar.discover_clips(filepath=str(other)) == {'FINISHED'}
    assert props.take_file == str(other) and props.take_object != take
    bpy.context.view_layer.objects.active = take
    assert bpy.ops.motion_grammar.discover_clips('INVOKE_DEFAULT') == {'FINISHED'}
    assert props.take_file == str(snu_take) and props.take_object == take
    assert _markers() == expected
    # selecting a clip in the list jumps to it
    props.active_index = 3
    scene = bpy.context.scene
    assert scene.frame_current == 1 + engine_proposals[3]["start"]
    assert scene.use_preview_range and (scene.frame_preview_start, scene.frame_preview_end) \
        == (1 + engine_proposals[3]["start"], 1 + engine_proposals[3]["end"])
    assert [m.frame for m in scene.timeline_markers if m.select] == [scene.frame_current]


def test_undo_of_discover(snu_take, ops):
    bpy.ops.ed.undo_push(message="before discover")
    assert bpy.ops.motion_grammar.discover_clips('EXEC_DEFAULT', True,
                                                 filepath=str(snu_take)) == {'FINISHED'}
    assert len(_emb().proposals) and len(bpy.context.scene.timeline_markers)
    bpy.ops.ed.undo()
    assert not len(_emb().proposals) and not len(bpy.context.scene.timeline_markers)
    assert ops.find_take(bpy.context.scene, snu_take) is None


def test_cmu_take_is_refused_and_nothing_changes(snu_take, shared_mocap, ops, mg):
    cmu = sorted((shared_mocap / "cmu_mb2").glob("*.bvh"))[0]
    errors = mg("motion_grammar_addon.errors")
    with pytest.raises(errors.LibraryError) as info:
        ops.propose_clips(cmu)
    assert "another skeleton" in str(info.value) and "embed train" in str(info.value.hint)
    assert bpy.ops.motion_grammar.discover_clips(filepath=str(snu_take)) == {'FINISHED'}
    before = (_markers(), [(i.start, i.terminal) for i in _emb().proposals],
              sorted(o.name for o in bpy.data.objects), len(bpy.data.actions),
              _emb().take_file)
    with pytest.raises(RuntimeError, match="another skeleton"):
        bpy.ops.motion_grammar.discover_clips(filepath=str(cmu))
    after = (_markers(), [(i.start, i.terminal) for i in _emb().proposals],
             sorted(o.name for o in bpy.data.objects), len(bpy.data.actions),
             _emb().take_file)
    assert after == before


# ------------------------------------------------------------------ review + library
def test_review_and_add_accepted_to_library(snu_take, engine_proposals, ops, mg, tmp_path):
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "review.blend"))
    _show(ops, mg, snu_take, engine_proposals)
    props = _emb()
    items = list(props.proposals)
    assert len(items) == len(engine_proposals)
    keep, relabel = items[1], items[2]
    new_label = relabel.second
    # one click each: accept, take the runner-up (relabel + accept), reject the rest
    assert bpy.ops.motion_grammar.review_clip(index=1, action='ACCEPT') == {'FINISHED'}
    assert bpy.ops.motion_grammar.review_clip(index=2, action='SECOND') == {'FINISHED'}
    assert relabel.terminal == new_label and relabel.state == 'ACCEPTED'
    for index in range(len(items)):
        if index not in (1, 2):
            assert bpy.ops.motion_grammar.review_clip(index=index, action='REJECT') \
                == {'FINISHED'}
    wanted = sorted([(keep.start, keep.end, keep.proposed),
                     (relabel.start, relabel.end, new_label)])
    # the take armature plays the file: timeline frame 1 + f is BVH frame f (engine FK, 1 mm)
    motion_pkg = mg("motion_grammar_addon.motion")
    court = mg("motion_grammar_addon.motion.units").to_court_frame(
        motion_pkg.read_bvh(snu_take), "cm")
    world = mg("motion_grammar_addon.motion.fk").forward_kinematics(court)
    arm = mg("blender_io.armature")
    bpy.context.scene.frame_set(1 + relabel.start)
    got = arm.evaluated_joint_positions(props.take_object)
    assert np.abs(got - world[relabel.start]).max() < 1e-3
    # markers follow the review: only the two kept, the relabelled one renamed
    assert _markers() == sorted([(1 + keep.start, f"{keep.proposed} {keep.confidence:.2f}"),
                                 (1 + relabel.start, f"{new_label} {relabel.confidence:.2f}")])

    bpy.ops.ed.undo_push(message="before add")
    assert bpy.ops.motion_grammar.add_discovered_clips('EXEC_DEFAULT', True) == {'FINISHED'}
    lib = _lib()
    got = sorted((c.start, c.end, c.terminal) for c in lib.clips)
    assert got == wanted
    assert all(c.action is not None and c.length == c.end - c.start + 1 for c in lib.clips)
    assert all(c.source.endswith("s_003_1_1.bvh") or "s_003_1_1" in c.source for c in lib.clips)
    csv_path = tmp_path / "review_discovered_clips.csv"
    assert Path(props.discovered_csv) == csv_path
    with csv_path.open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert sorted((int(r["start"]), int(r["end"]), r["label"]) for r in rows) == wanted
    # event frames estimated from the motion, inside the clip, for terminals that have one
    events = mg("motion_grammar_addon.embedding.discover").clip_events(snu_take, wanted)
    for row in rows:
        (start, end, label) = (int(row["start"]), int(row["end"]), row["label"])
        expected = events[wanted.index((start, end, label))]
        assert int(row["event_frame"]) == (-1 if expected is None else expected[1])
        if expected is not None:
            assert start <= int(row["event_frame"]) <= end
    assert [s.kind for s in lib.sources] == ['CSV']
    # the engine library the synthesis reads holds the same clips
    engine_lib = mg("blender_io.library_store").engine_library(bpy.context.scene)
    assert sorted((c.start, c.end, c.terminal) for c in engine_lib.clips) == wanted
    for clip in engine_lib.clips:
        expected = events[wanted.index((clip.start, clip.end, clip.terminal))]
        if expected is not None:
            assert clip.events.get(expected[0]) == expected[1] - clip.start
    assert all(i.added_clip for i in (keep, relabel))

    # a second press adds nothing
    assert bpy.ops.motion_grammar.add_discovered_clips() == {'CANCELLED'}
    assert sorted((c.start, c.end, c.terminal) for c in lib.clips) == wanted
    # nor does accepting the same clips again after a fresh discovery
    _show(ops, mg, snu_take, engine_proposals)
    for item in _emb().proposals:
        if (item.start, item.end) in {(w[0], w[1]) for w in wanted}:
            item.state = 'ACCEPTED'
            item.terminal = next(w[2] for w in wanted if (w[0], w[1]) == (item.start, item.end))
    assert bpy.ops.motion_grammar.add_discovered_clips() == {'FINISHED'}
    assert sorted((c.start, c.end, c.terminal) for c in _lib().clips) == wanted
    with csv_path.open(newline="") as handle:
        assert len(list(csv.DictReader(handle))) == 2



def test_undo_of_add_to_library(snu_take, engine_proposals, ops, mg, tmp_path):
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "undo.blend"))
    _show(ops, mg, snu_take, engine_proposals)
    bpy.ops.ed.undo_push(message="discovered")
    assert bpy.ops.motion_grammar.review_clip('EXEC_DEFAULT', True, index=0, action='ACCEPT') \
        == {'FINISHED'}
    bpy.ops.ed.undo()
    assert _emb().proposals[0].state == 'PENDING'          # the click is one undo step
    _emb().proposals[0].state = 'ACCEPTED'
    bpy.ops.ed.undo_push(message="reviewed")
    assert bpy.ops.motion_grammar.add_discovered_clips('EXEC_DEFAULT', True) == {'FINISHED'}
    assert len(_lib().clips) == 1
    bpy.ops.ed.undo()
    assert len(_lib().clips) == 0
    assert not _emb().proposals[0].added_clip and _emb().proposals[0].state == 'ACCEPTED'
    # and adding again after the undo works (the CSV row is reused, not duplicated)
    assert bpy.ops.motion_grammar.add_discovered_clips() == {'FINISHED'}
    assert len(_lib().clips) == 1


def test_a_file_saved_while_training_opens_idle(tmp_path):
    _emb().running = True
    path = tmp_path / "saved_while_training.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    bpy.ops.wm.open_mainfile(filepath=str(path))
    assert not _emb().running
    assert bpy.ops.motion_grammar.train_embedding.poll()


def test_a_library_loaded_from_a_file_is_not_rebuilt_over(snu_take, engine_proposals, ops, mg,
                                                          tmp_path):
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "loaded.blend"))
    shipped = mg("motion_grammar_addon.library").default_library_path()
    assert bpy.ops.motion_grammar.load_library(filepath=str(shipped)) == {'FINISHED'}
    clips = len(_lib().clips)
    _show(ops, mg, snu_take, engine_proposals)
    _emb().proposals[0].state = 'ACCEPTED'
    with pytest.raises(RuntimeError, match="loaded from a library file"):
        bpy.ops.motion_grammar.add_discovered_clips()
    assert len(_lib().clips) == clips and _lib().library_file == str(shipped)
    assert not (tmp_path / "loaded_discovered_clips.csv").exists()
    assert not _emb().proposals[0].added_clip


def test_review_many(snu_take, engine_proposals, ops, mg):
    _show(ops, mg, snu_take, engine_proposals)
    props = _emb()
    threshold = sorted(i.confidence for i in props.proposals)[len(props.proposals) // 2]
    props.confidence_threshold = threshold
    assert bpy.ops.motion_grammar.review_clips(action='ACCEPT_CONFIDENT') == {'FINISHED'}
    accepted = [i for i in props.proposals if i.state == 'ACCEPTED']
    assert accepted and all(i.confidence >= threshold for i in accepted)
    assert bpy.ops.motion_grammar.review_clips(action='REJECT_PENDING') == {'FINISHED'}
    assert all(i.state in ('ACCEPTED', 'REJECTED') for i in props.proposals)
    assert len(bpy.context.scene.timeline_markers) == len(accepted)
    assert bpy.ops.motion_grammar.review_clips(action='RESET') == {'FINISHED'}
    assert len(bpy.context.scene.timeline_markers) == len(props.proposals)


def test_relabel_offers_the_grammars_terminals(mg, ops):
    grammar = mg("motion_grammar_addon.grammar").load_grammar("basketball")
    items = ops.MOTIONGRAMMAR_PG_proposed_clip.bl_rna.properties["terminal"].enum_items
    assert sorted(e.identifier for e in items) == sorted(grammar.terminals)


# ------------------------------------------------------------------ training
def test_train_in_background_on_the_library_sources(tiny_snu, snu_take, tmp_path, mg, ops,
                                                    jobs):
    """The library: a tiny SNU folder (.lab labels) + two clips accepted from discovery on
    another take; training reads both, the discovered clips as labelled spans."""
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "train.blend"))
    assert bpy.ops.motion_grammar.import_bvh(source='FOLDER', directory=str(tiny_snu)) \
        == {'FINISHED'}
    assert bpy.ops.motion_grammar.discover_clips(filepath=str(snu_take)) == {'FINISHED'}
    accepted = list(_emb().proposals)[3:5]
    for item in accepted:
        item.state = 'ACCEPTED'
    assert bpy.ops.motion_grammar.add_discovered_clips() == {'FINISHED'}

    sources, segments = ops.training_inputs(bpy.context.scene)   # no scratch folder needed
    assert sources == [tiny_snu.resolve()] and len(segments) == 2
    corpus = mg("motion_grammar_addon.embedding.corpus")
    takes, _terms = corpus.load_corpus(sources, segments=segments)
    by_name = {t.name: t for t in takes}
    assert sorted(by_name) == ["s_003_1_1", "s_004_1_1", "s_004_1_2"]
    assert sorted(by_name["s_003_1_1"].clips) == sorted((i.start, i.end, i.terminal)
                                                        for i in accepted)
    labelled = sum(int((t.labels >= 0).sum()) for t in takes)

    props = _emb()
    props.epochs, props.head_epochs = 1, 3
    assert bpy.ops.motion_grammar.train_embedding() == {'FINISHED'}
    model_path = Path(props.model_file)
    assert model_path == Path(_lib().library_file).with_suffix(".mgemb")
    assert model_path.is_file() and not jobs.partial_path(model_path).exists()
    model = mg("motion_grammar_addon.embedding.bundle").load_model(model_path)
    assert model.info["takes"] == ["s_003_1_1", "s_004_1_1", "s_004_1_2"]
    assert model.info["epochs"] == 1 and model.info["labelled_frames"] == labelled
    assert {"dribble", "pass", "catch"} <= set(model.terminals)
    assert not props.running and "Trained on" in props.status
    # the scene's model is now the one Discover uses
    assert bpy.ops.motion_grammar.discover_clips(filepath=str(snu_take)) == {'FINISHED'}
    assert _emb().discovered_with == str(model_path)
    assert {i.terminal for i in _emb().proposals} <= set(model.terminals)


def test_live_progress_as_the_modal_timer_shows_it(tiny_snu, tmp_path, ops, mg, jobs):
    """Poll a running job like the modal timer does: the panel's stage, message and fraction
    move forward through the training stages while the worker runs."""
    panel = mg("panels.embedding_panel")
    props = _emb()
    props.running = True
    out = tmp_path / "live.mgemb"
    job = jobs.TrainingJob(jobs.TrainInputs([tiny_snu], out, epochs=2, head_epochs=3)).start()
    seen, fractions = set(), []
    while job.poll(timeout=0.05) == "running":
        line = ops.show_progress(props, job)
        assert line.startswith("Embedding: ")
        if "epoch" in job.progress.report.values:
            seen.add(props.stage)
            fractions.append(props.fraction)
            assert "epoch" in props.message
            assert any("epoch" in text for text in panel.training_lines(props))
    assert job.state == "done", job.error
    ops.show_progress(props, job)
    stages = {"layer 1", "layer 2", "layer 3", "layer 4", "fine-tune", "temporal head"}
    # the timer shows the latest report of each poll: stages seen move forward, head last
    assert seen <= stages and len(seen) >= 2 and props.stage == "temporal head"
    assert fractions == sorted(fractions)
    assert not out.exists() and jobs.partial_path(out).is_file()   # only commit() publishes
    assert job.commit() == out and out.is_file()
    props.running = False


def test_cancelled_or_failed_training_changes_nothing(tiny_snu, tmp_path, ops, jobs):
    out = tmp_path / "cancelled.mgemb"
    job = jobs.TrainingJob(jobs.TrainInputs([tiny_snu], out, epochs=50)).start()
    while job.poll(timeout=0.05) == "running" and job.progress.report.stage in ("starting",
                                                                                "reading"):
        pass
    job.cancel()
    assert job.wait() == "cancelled"
    job.discard()
    assert not out.exists() and not jobs.partial_path(out).exists()
    assert job.progress.report.stage in ("reading", "layer 1", "layer 2")
    # a failed run through the operator: the scene keeps its model setting
    empty = tmp_path / "no_bvh"
    empty.mkdir()
    props = _emb()
    props.model_file = "/keep/this.mgemb"
    props.train_folder = str(empty)
    with pytest.raises(RuntimeError, match="no BVH files found"):   # invoke = execute here
        bpy.ops.motion_grammar.train_embedding('INVOKE_DEFAULT')
    assert props.model_file == "/keep/this.mgemb" and props.status.startswith("Failed")
    assert not props.running
    assert not list(empty.iterdir())


def test_training_needs_sources(ops, mg):
    errors = mg("motion_grammar_addon.errors")
    with pytest.raises(errors.LibraryError, match="no source takes"):
        ops.training_inputs(bpy.context.scene)


def test_without_torch_discovery_works_and_training_says_it_needs_torch(snu_take, mg,
                                                                        engine_proposals,
                                                                        tmp_path, monkeypatch):
    panel = mg("panels.embedding_panel")
    monkeypatch.setitem(sys.modules, "torch", None)          # import torch now fails
    assert panel.torch_available() is False
    assert bpy.ops.motion_grammar.discover_clips(filepath=str(snu_take)) == {'FINISHED'}
    assert [(i.start, i.end, i.terminal) for i in _emb().proposals] == \
        [(p["start"], p["end"], p["terminal"]) for p in engine_proposals]
    _emb().train_folder = str(tmp_path)
    with pytest.raises(RuntimeError, match="training the motion embedding needs it"):
        bpy.ops.motion_grammar.train_embedding()
    assert "pip install torch" in _emb().status and not _emb().running


def test_panels_and_operators_are_registered(mg):
    for name in ("MOTIONGRAMMAR_PT_embedding", "MOTIONGRAMMAR_PT_embedding_train",
                 "MOTIONGRAMMAR_PT_embedding_discover", "MOTIONGRAMMAR_UL_proposals"):
        assert hasattr(bpy.types, name), name
    for op in ("train_embedding", "cancel_embedding", "discover_clips", "review_clips",
               "review_clip", "add_discovered_clips"):
        rna = getattr(bpy.ops.motion_grammar, op).get_rna_type()
        assert rna.identifier.endswith(op)
    flags = bpy.ops.motion_grammar.add_discovered_clips.bl_options
    assert {'REGISTER', 'UNDO'} <= set(flags)
