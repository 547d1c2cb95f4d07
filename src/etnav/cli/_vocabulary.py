"""The command line's vocabulary, as data: every option name of every command, what it
means (a phrase its help contains, in every command that has it) and the kinds of value
it takes; which options every command has; the deprecated spellings and what replaces
them (:func:`etnav.cli.app.renamed`). ``docs/user-guide.md`` ("Command-line
conventions") lists the same names and ``tests/test_cli_vocabulary.py`` checks both.

Kinds: ``flag``; ``number`` (one float), ``integer``, ``text``, ``path`` (one value);
``pair`` (two numbers, ``--goal X Y``); ``list`` (repeatable, each value a comma list:
numbers, or for ``--disturbance``/``--slip`` one value ``D`` or pair ``D1,D2`` each).
"""

from __future__ import annotations

#: option -> (a phrase of its help, the kinds it takes). An option that takes one value
#: in a command of one run and several in a sweep has both ``number`` and ``list``.
VOCABULARY: dict[str, tuple[str, tuple[str, ...]]] = {
    # every command (or every one that writes files, or draws random numbers)
    "--help": ("show this message", ("flag",)),
    "--quiet": ("no progress bar", ("flag",)),
    "--json": ("json", ("flag",)),
    "--out": ("", ("text",)),  # the output: a file or a folder, said by each command
    "--seed": ("seed", ("integer",)),
    # the initial pose and the waypoint (m, deg at the command line, rad for --theta)
    "--distance": ("initial distance", ("number", "list")),
    "--heading": ("initial heading error", ("number", "list")),
    "--x": ("initial x", ("number",)),
    "--y": ("initial y", ("number",)),
    "--theta": ("initial heading, rad", ("number",)),
    "--goal": ("waypoint", ("pair",)),
    # the law, the limits, the trigger
    "--controller": ("control law", ("text",)),
    "--param": ("law parameter", ("list",)),
    "--k1": ("gain k1", ("number",)),
    "--k2": ("gain k2", ("number",)),
    "--eta": ("gain eta", ("number",)),
    "--u1max": ("max linear speed, m/s", ("number",)),
    "--u2max": ("max turn rate, rad/s", ("number",)),
    "--trigger": ("trigger", ("text",)),
    "--tparam": ("trigger parameter", ("list",)),
    "--alpha": ("alpha", ("number",)),
    "--gamma": ("gamma", ("number",)),
    "--rate": ("tick rate, hz", ("number",)),
    "--tie": ("tie in (9)", ("text",)),
    "--eps": ("target radius, m", ("number",)),
    "--stop": ("crossing", ("text",)),
    "--t-max": ("time limit, s", ("number",)),
    "--strict": ("(7)/(8)", ("flag",)),
    # the stages (docs/stages.md)
    "--noise-xy": ("position noise", ("number", "list")),
    "--noise-theta": ("heading noise", ("number", "list")),
    "--p-drop": ("probabilit", ("number", "list")),
    "--delay": ("input delay", ("number", "list")),
    "--disturbance": ("disturbance", ("text", "list")),
    "--slip": ("slip", ("text", "list")),
    "--observer": ("observer", ("text", "list")),
    # inputs and outputs of one run
    "--cases": ("csv of runs", ("path",)),
    "--plot": ("save path", ("text",)),
    "--trajectory": ("trajectory", ("text",)),
    "--mp4": ("video", ("text",)),
    "--fps": ("frames per second", ("number",)),
    "--speed": ("faster than real time", ("number",)),
    "--bag": ("ros 2 bag", ("text",)),
    "--bag-split": ("new part of the bag", ("text",)),
    # fleets and the robustness studies
    "--compare": ("periodic controller", ("flag",)),
    "--animation": ("animation", ("flag",)),
    "--schedule": ("gains per leg", ("text",)),
    "--loss": ("loss rate", ("list",)),
    "--net-delay": ("network delay", ("list",)),
    "--mean-burst": ("mean loss burst", ("number",)),
    "--single": ("single-robot study", ("flag",)),
    "--method": ("law/trigger/observer", ("list",)),
    "--reps": ("repetitions", ("integer",)),
    # the studies (tune, reproduce, compare)
    "--settings": ("settings toml", ("path",)),
    "--write-settings": ("write the settings", ("text",)),
    "--force": ("replace the settings", ("flag",)),
    "--figures": ("pareto", ("flag",)),
    "--w-c": ("communication weight", ("number",)),
    "--store": ("chunk storage", ("text",)),
    "--scheduler": ("dask scheduler", ("text",)),
    "--local-cluster": ("dask worker", ("integer",)),
    # the live link (docs/ros.md)
    "--time-scale": ("simulated seconds per wall-clock second", ("number",)),
    "--port": ("router port", ("integer",)),
    "--run": ("run id", ("text",)),
    "--timeout": ("wall-clock limit, s", ("number",)),
    "--secure": ("tls", ("flag",)),
    "--secure-dir": ("folder of a security setup", ("text",)),
    "--network-model": ("[network]", ("flag",)),
    "--lost-after": ("lost", ("number",)),
    "--name": ("robot name", ("list",)),
    "--robots": ("the robots a:b", ("text",)),
    "--command-log": ("csv row per command", ("text",)),
    # maps and the planner (docs/world.md)
    "--start": ("start position", ("pair",)),
    "--radius": ("footprint radius, m", ("number",)),
    "--corridor": ("lateral deviation", ("number",)),
    "--map": ("map_server yaml file", ("text",)),
    # onboard collision avoidance (docs/world.md)
    "--avoid": ("collision avoidance", ("flag",)),
    "--avoidance": ("collision avoidance on or off", ("text", "list")),
    "--margin": ("separation the avoidance keeps", ("number", "list")),
    "--sense-radius": ("how far each robot senses", ("number", "list")),
    "--replan-window": ("replans a stuck robot", ("number",)),
    "--fleet-size": ("first n robots", ("list",)),
    "--fleet": ("fleet scenario", ("text",)),
    "--cmd-vel-stamped": ("twiststamped", ("flag",)),
    "--foxglove": ("foxglove app", ("integer",)),
}


#: The positional arguments: SCENARIO (a fleet scenario: TOML file or built-in name)
#: and FOLDER (an output folder, ``etnav report``).
ARGUMENTS = {"SCENARIO": "scenario toml file", "FOLDER": "output folder",
             "MAP": "map_server yaml file"}

#: The short options, one meaning each.
SHORT = {"-h": "--help", "-o": "--out", "-q": "--quiet", "-d": "--distance"}

#: Every command has ``--json``; ``-q/--quiet`` every command with a progress bar or
#: notes on stderr (the live link's three print neither); ``--out`` every command that
#: writes files (the live link's write a ROS 2 bag with ``--bag``); ``--seed`` every
#: command whose random draws the command line sets.
ALL = ("simulate", "fleet", "robustness", "tune", "reproduce", "compare", "report",
       "live", "supervise", "robot", "plan", "router")
QUIET = ("simulate", "fleet", "robustness", "tune", "reproduce", "compare", "report")
OUT = QUIET
SEED = ("simulate", "fleet", "robustness")

#: Deprecated spellings (for one release), per command: old -> new; ``"SCENARIO"``: the
#: positional argument now; ``""``: a flag dropped (it was the default).
DEPRECATED: dict[str, dict[str, str]] = {
    "robustness": {"--tau": "--delay", "--headings": "--heading",
                   "--distances": "--distance"},
    "supervise": {"--wait": "--timeout"},
    "robot": {"--wait": "--timeout", "--scenario": "SCENARIO"},
    "live": {"--no-secure": ""},
}
#: A flag that took a folder before: ``--secure DIR`` is ``--secure --secure-dir DIR``.
FOLDER_OF_FLAG = {"supervise": {"--secure": "--secure-dir"},
                  "robot": {"--secure": "--secure-dir"}}
