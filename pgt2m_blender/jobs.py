"""Background jobs in the UI: an operator that owns its job and reports from itself.

A job's operator stays modal while the worker thread runs (``RUNNING_MODAL``, letting every
event pass), ticks on a window-manager timer, and ends with ``self.report``: that is what puts a
result or an error in the status bar and the Info editor, which reports made from a
``bpy.app.timers`` callback never reach. Ending as ``FINISHED`` also pushes the operator's undo
step with the scene data the job changed.

In background mode (scripts, tests) no event loop runs, so jobs run at once in the caller's
thread, unless a benchmark that ticks :func:`poll` itself turns ``SYNC_IN_BACKGROUND`` off.
"""

from __future__ import annotations

import bpy

from . import state

POLL_SECONDS = 0.2
SYNC_IN_BACKGROUND = True


def redraw_sidebars() -> None:
    """Ask every 3D view to redraw (its sidebar shows the job's progress)."""
    wm = bpy.context.window_manager
    for window in wm.windows if wm else ():
        for area in window.screen.areas:
            if area.type == "VIEW_3D":
                area.tag_redraw()


def poll(apply) -> tuple[str, str] | None:
    """One tick on the main thread: redraw the progress; once the current job is done, apply it
    with ``apply(job, scene) -> (level, message)``, write the scene's status line and return
    (level, message). None while the job runs (or when there is none)."""
    job = state.current_job
    if job is None:
        return None
    redraw_sidebars()
    if not job.done:
        return None
    state.current_job = None
    scene = bpy.data.scenes.get(job.scene_name)
    level, message = apply(job, scene)
    if scene is not None:
        scene.pgt2m.status = message
    redraw_sidebars()
    return level, message


class StatusReports:
    """Mixin for operators: :meth:`fail` reports an error and puts it on the panel's status line,
    so the line never shows an older message than the last thing that happened. (A ``report``
    override would never be called: bpy finds the RNA function first.)"""

    def fail(self, message: str) -> set[str]:
        self.report({"ERROR"}, message)
        scene = bpy.context.scene
        if scene is not None and hasattr(scene, "pgt2m"):
            scene.pgt2m.status = message
        return {"CANCELLED"}


class JobOperator(StatusReports):
    """Mixin for operators whose work runs as a :class:`state.Job`: call :meth:`run_job` from
    ``execute`` and define ``apply_job(job, scene) -> (level, message)``, which puts the
    outcome into Blender data on the main thread."""

    _timer = None

    def apply_job(self, job: state.Job, scene) -> tuple[str, str]:
        raise NotImplementedError

    def run_job(self, context, job: state.Job) -> set[str]:
        if state.current_job is not None:
            return self.fail(f"a {state.current_job.noun} is already running: wait or press Cancel")
        if bpy.app.background and SYNC_IN_BACKGROUND:
            job.run()
            level, message = self.apply_job(job, context.scene)
            context.scene.pgt2m.status = message
            self.report({level}, message)
            return {"FINISHED"} if job.outcome.result is not None else {"CANCELLED"}
        state.current_job = job
        context.scene.pgt2m.status = f"{job.label.lower()}..."
        job.start()
        if bpy.app.background:
            return {"FINISHED"}  # no window to be modal in: the caller ticks poll()
        wm = context.window_manager
        self._timer = wm.event_timer_add(POLL_SECONDS, window=context.window)
        wm.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        if event.type != "TIMER":
            return {"PASS_THROUGH"}  # the UI stays fully usable while the job runs
        job = state.current_job
        ended = poll(self.apply_job)
        if ended is None:
            return {"PASS_THROUGH"} if job is not None else self._end(context, {"CANCELLED"})
        level, message = ended
        self.report({level}, message)
        return self._end(context, {"FINISHED"} if level != "ERROR" and job.outcome.result is not None else {"CANCELLED"})

    def cancel(self, context):
        """Blender ends the modal (a file is loaded, the window closes): stop the worker."""
        if state.current_job is not None:
            state.current_job.cancel()
            state.current_job = None
        self._end(context, {"CANCELLED"})

    def _end(self, context, result: set[str]) -> set[str]:
        if self._timer is not None:
            context.window_manager.event_timer_remove(self._timer)
            self._timer = None
        return result
