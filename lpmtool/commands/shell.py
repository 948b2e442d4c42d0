"""`lpmtool shell [SCENE]`: a warm session that grounds one instruction per line.

The models load once and every scene's observation is read once, so after the first instruction an answer costs
what the chain costs (LPM, perception, SG: tens of milliseconds) instead of a process start. On a terminal it
prompts, with line editing and a history kept in ``.cache/shell_history`` (readline); otherwise it reads
standard input one line at a time without prompting, so scripts can pipe instructions in::

    printf ':scene scene01\\npick up the green cup\\n:complete\\npick up the cube\\n' | lpmtool shell

Lines that start with ``:`` are session commands (``:help`` lists them); empty lines and ``#`` comments are
skipped; anything else is an instruction, answered as ``lpmtool ground`` answers it (``--json``: one JSON object
per line). The session is a conversation (`lpmtool.conversation`): after an ``ambiguous`` answer the next line
may answer its question ("the white one", "the leftmost", "the second", "both"), resolved among the candidates
only, and "it" / "them" in the next instruction refer to the last referent; the shell prints what an answer
resolved and the constraint, and each ``--json`` line says which question it answered (``answered``) and which
it asks (``question``). A bad line (unknown word, ungrammatical text, unknown scene, a command it does not know) prints the
one-line error on stderr and the session goes on; when reading a script, the exit code is then 2 (0 if every
line was good).
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, TextIO

import typer

from lpmtool.output import json_default

HELP = """\
session commands:
  :scene ID|FOLDER   ground in this scene (a scene id, or a folder with rgb.png, depth.png, camera.json)
  :complete          complete perception (T4, T5) from now on
  :adaptive          adaptive perception (T2, T3) from now on (the default)
  :png FILE          draw the last answer on the scene (PNG; objects labelled c11 (o12))
  :json              print the last answer as one JSON object
  :help              this list
  :quit              end the session (also Ctrl-D)
anything else is an instruction, e.g.  pick up the leftmost blue gear
after a question, a line may answer it:  the white one | the leftmost | the second | both | all of them
"it" / "them" refer to the last referent:  put it in the orange cup"""

COMMANDS = ("scene", "complete", "adaptive", "png", "json", "help", "quit", "exit")


class Session:
    """The state of one shell: the grounder, the current scene and mode, and the last answer.

    `handle(line)` does what one line says and returns False when the session should end. Output goes through
    `out` (answers) and `err` (errors and notes), one line per call.
    """

    def __init__(self, grounder: Any, *, scene: str | None = None, complete: bool = False, as_json: bool = False,
                 noise: str = "none", seed: int = 0, out: Callable[[str], None] | None = None,
                 err: Callable[[str], None] | None = None) -> None:
        self.grounder = grounder
        self.complete = complete
        self.as_json = as_json
        self.noise, self.seed = noise, seed
        self.out = out or (lambda line: print(line, flush=True))
        self.err = err or (lambda line: print(line, file=sys.stderr, flush=True))
        self.scene: str | None = None  # what the user named (id or folder)
        self.scene_id: str | None = None  # the simulated scene it shows, for true ids (None for real frames)
        self.source: Any = None  # the current scene's `lpmtool.grounder.Source`
        self.last: Any = None  # the last GroundResult
        self.conversation: Any = None  # lpmtool.conversation.Conversation, made with the grounder
        self.last_observation: Any = None
        self.bad_lines = 0
        from lpmtool.evaluation.matching import TrueIds
        from lpmtool.grounder import Observations

        # the grounder's loader when there is one already; else the shell command hands this one to the grounder
        self.observations = grounder.observations if grounder is not None else Observations()
        self.true_ids = TrueIds()  # each scene's ground truth read once, for the ids shown as c11 (o12)
        if scene is not None:
            self.set_scene(scene)

    # -- session commands ---------------------------------------------------------------------------------------

    @property
    def observation(self) -> Any:
        return self.source.observation if self.source is not None else None

    def set_scene(self, scene: str) -> None:
        self.source = self.observations.load(scene, self.noise, self.seed)  # BadInput if unknown
        self.scene_id = self.source.scene
        self.scene = scene
        if self.source.note:
            self.err(f"lpmtool: note: {self.source.note}")

    def handle(self, line: str) -> bool:
        """Do what `line` says; False ends the session. Bad input is reported on `err` and counted."""
        from lpmtool.errors import LpmError

        text = line.strip()
        if not text or text.startswith("#"):
            return True
        try:
            if text.startswith(":"):
                return self._command(text[1:])
            self.ground(text)
        except LpmError as exc:
            self.bad_lines += 1
            self.err(f"lpmtool: error: {exc}")
            if self.as_json:
                self.out(json.dumps({"input": text, "error": str(exc)}))
        return True

    def _command(self, text: str) -> bool:
        from lpmtool.errors import BadInput, did_you_mean

        name, _, arg = text.strip().partition(" ")
        name, arg = name.lower(), arg.strip()
        if name in ("quit", "exit", "q"):
            return False
        if name == "help":
            self._say({"help": HELP}, HELP)
        elif name == "scene":
            if not arg:
                raise BadInput(":scene needs a scene id or an observation folder, e.g. :scene scene01")
            self.set_scene(arg)
            shows = f" ({self.scene_id})" if self.scene_id not in (None, arg) else ""
            self._say({"scene": self.scene, "true_scene": self.scene_id}, f"scene         {self.scene}{shows}")
        elif name in ("complete", "adaptive"):
            self.complete = name == "complete"
            self._say({"mode": name}, f"mode          {name}")
        elif name == "png":
            if not arg:
                raise BadInput(":png needs a file name, e.g. :png answer.png")
            if self.last is None:
                raise BadInput(":png draws the last answer: ground an instruction first")
            from lpmtool import picture

            path = picture.save(self.last, self.last_observation, arg)
            self._say({"png": str(path)}, f"picture       {path}")
        elif name == "json":
            if self.last is None:
                raise BadInput(":json prints the last answer: ground an instruction first")
            self.out(json.dumps(self.last.to_json(), default=json_default))
        else:
            hint = did_you_mean(name, COMMANDS)
            raise BadInput(f"unknown session command ':{name}'" + (f"; {hint}" if hint else "") + " (:help lists them)")
        return True

    def _say(self, obj: dict[str, Any], text: str) -> None:
        """A session command's answer: `obj` as one JSON line in --json mode, else `text`."""
        self.out(json.dumps(obj) if self.as_json else text)

    # -- instructions -------------------------------------------------------------------------------------------

    def ground(self, text: str) -> Any:
        from lpmtool.errors import BadInput

        t0, cpu0 = time.perf_counter(), time.process_time()
        if self.source is None:
            raise BadInput("no scene yet: start with `lpmtool shell SCENE` or say :scene ID (e.g. :scene scene01)")
        from lpmtool.conversation import Conversation

        if self.conversation is None or self.conversation.grounder is not self.grounder:
            self.conversation = Conversation(self.grounder)
        if self.last_observation is not None and self.observation is not self.last_observation:
            self.conversation.pending = self.conversation.last_referent = None  # another scene: a new topic
        turn = self.conversation.say(self.source, text, complete=self.complete,
                                     true_ids=self.true_ids)  # bad text -> BadInput
        result = turn.result
        self.last, self.last_observation = result, self.observation
        result.timings["shell_s"] = time.perf_counter() - t0
        result.timings["shell_cpu_s"] = time.process_time() - cpu0  # the machine may be shared: CPU time too
        if self.as_json:
            self.out(json.dumps(turn.to_json(), default=json_default))
        else:
            from lpmtool.commands.models import print_result

            if turn.answered is not None:
                chosen = ", ".join(f"{c} ({result.true_ids[c]})" if result.true_ids.get(c) else c for c in turn.chosen)
                self.out(f"answer        {text!r} to question {turn.answered.number} "
                         f"({turn.answered.text}): {chosen or 'none of the candidates'}")
            print_result(result, echo=self.out)
            if turn.answered is not None and result.constraints:
                self.out(f"resolved      {', '.join(result.constraints)}")
        return result


def _interactive_lines(history: Path) -> Iterator[str]:
    """Prompted lines with readline editing and a history file; Ctrl-C drops the line, Ctrl-D ends."""
    try:
        import readline
    except ImportError:  # pragma: no cover - no readline on this platform: plain input()
        readline = None
    if readline is not None:
        try:
            readline.read_history_file(history)
        except OSError:
            pass
        readline.set_history_length(1000)
    try:
        while True:
            try:
                yield input("lpmtool> ")
            except KeyboardInterrupt:
                print("", file=sys.stderr)
                continue
            except EOFError:
                print("", file=sys.stderr)
                return
    finally:
        if readline is not None:
            try:
                history.parent.mkdir(parents=True, exist_ok=True)
                readline.write_history_file(history)
            except OSError:
                pass


def _script_lines(stream: TextIO) -> Iterator[str]:
    while True:
        line = stream.readline()
        if not line:
            return
        yield line


def register(app: typer.Typer) -> None:
    @app.command("shell")
    def shell(
        scene: str = typer.Argument(None, help="Scene id (e.g. scene01) or observation folder to start in; "
                                    "`:scene` changes it."),
        complete: bool = typer.Option(False, "--complete", help="Start in complete perception (T4, T5)."),
        noise: str = typer.Option("none", "--noise", help="Depth-noise model on every observation: none, kinect "
                                  "or realsense (seeded by --seed)."),
        seed: int = typer.Option(0, "--seed", help="Seed of the depth-noise model."),
        beam: int = typer.Option(None, "--beam", help="Beam width of both models, 1 to 64 (default: as trained, 4; "
                                  "the cost grows faster than the beam: 64 takes about 20x as long as 4)."),
        models: Path = typer.Option(None, "--models", help="Models folder (default: models/ or $LPMTOOL_MODELS)."),
        grammar: str = typer.Option("extended", "--grammar", help="Grammar of the text: extended (what a person "
                                    "types: plurals, synonyms, pronouns) or paper (the appendix)."),
        as_json: bool = typer.Option(False, "--json", help="Print each answer as one JSON object on one line (the "
                                     "`ground --json` object, with timings.shell_s)."),
    ) -> None:
        """A warm interactive session: the models load once, then one instruction per line is grounded as
        `lpmtool ground` grounds it, in tens of milliseconds.

        On a terminal it prompts (line editing, history); otherwise it reads instructions from standard input,
        one per line, for scripts. Session commands: :scene ID|FOLDER, :complete, :adaptive, :png FILE, :json,
        :help, :quit. A bad line prints its one-line error and the session goes on; reading a script, the exit
        code is 2 if any line was bad.
        """
        from lpmtool import paths
        from lpmtool.commands.models import _note_if_stale, _use_models_dir, check_beam
        from lpmtool.grounder import Grounder
        from lpmtool.world.noise import check_noise_model

        check_noise_model(noise)
        check_beam(beam)
        from lpmtool.language import grammar as named_grammar

        named_grammar(grammar)  # an unknown grammar -> exit 2 before anything loads
        session = Session(None, scene=scene, complete=complete, as_json=as_json, noise=noise, seed=seed)
        folder = _use_models_dir(models)
        _note_if_stale(folder)
        # after the scene (bad input first); the observations the session read are the grounder's
        session.grounder = Grounder(folder, beam_width=beam, grammar=grammar, observations=session.observations)
        interactive = sys.stdin.isatty() and sys.stdout.isatty()
        if interactive:
            print("lpmtool shell: one instruction per line; :help for the session commands, :quit to end",
                  file=sys.stderr)
        lines = _interactive_lines(paths.cache_dir() / "shell_history") if interactive else _script_lines(sys.stdin)
        for line in lines:
            if not session.handle(line):
                break
        if session.bad_lines and not interactive:
            raise typer.Exit(2)
