"""Imported by the evaluation's fork server (:data:`.parallel.PRELOAD`): builds the plugin manager and
imports the task, robot and perception plugins there once (:func:`.parallel.warm`), so every worker
forked from the server starts with them instead of importing them itself."""

from .parallel import warm

warm()
