"""A Python executor on a tiny world, aligned by ContextFlow.

The world is a corridor of three rooms along x (metres): a bedroom, a
hallway and a bathroom, with a door between each and a sink in the bathroom.
The executors are plain Python: `route_nav` walks to the room or door its
stage names, `local_search` and `endpoint_approach` walk to the object. The
engine never sees the world; it sees what the body perceives (the room it is
in, the objects in view) and what the executors report, and decides, step by
step, when a stage is done and who carries the next.

Run it after `pip install ./python`:

    python examples/python_executor.py
"""

import math

import contextflow as cf

ROOMS = [("bedroom", 0.0, 4.0), ("hallway", 4.0, 10.0), ("bathroom", 10.0, 14.0)]
DOORS = [4.0, 10.0]
OBJECTS = [("bed", 1.0), ("sink", 13.2)]
STEP = 0.5  # metres per step
VIEW = 6.0  # metres an object is seen from, within the same room


def room_at(x):
    for name, lo, hi in ROOMS:
        if lo <= x < hi:
            return name
    return ROOMS[-1][0]


class Body:
    """Where the agent is, and what it perceives there."""

    def __init__(self):
        self.x = 1.5

    def observe(self):
        here = room_at(self.x)
        seen = []
        for label, ox in OBJECTS:
            if room_at(ox) == here and abs(ox - self.x) <= VIEW:
                seen.append({"label": label, "distance": abs(ox - self.x), "bearing": 0.0, "confidence": 0.9})
        for dx in DOORS:
            if abs(dx - self.x) <= VIEW:
                seen.append({"label": "door", "distance": abs(dx - self.x), "bearing": 0.0, "confidence": 0.8})
        return {"region": here, "detections": seen, "position": [self.x, 0.0]}


class Executors(cf.Executor):
    """The three executors the schema declares, behind one port."""

    def __init__(self, body):
        self.body = body
        self.name = None
        self.goal = None
        self.start_x = body.x
        self.status = "idle"

    def start(self, executor, goal):
        self.name, self.goal, self.start_x, self.status = executor, goal, self.body.x, "running"

    def stop(self):
        self.name, self.status = None, "idle"

    def restart(self):
        self.status = "running"

    def aim(self):
        """Where the current goal is, along x."""
        action, target = self.goal["action"], self.goal["target"]
        if action == "exit":
            _, lo, hi = next(r for r in ROOMS if r[0] == target)
            return hi + 0.5  # through the far door
        for name, lo, hi in ROOMS:
            if name == target:
                return (lo + hi) / 2
        for label, ox in OBJECTS:
            if label == target:
                return ox - 0.3
        return self.body.x

    def act(self):
        if self.status != "running":
            return
        aim = self.aim()
        if abs(aim - self.body.x) <= STEP / 2:
            self.status = "succeeded"
            return
        self.body.x += math.copysign(STEP, aim - self.body.x)

    def report(self):
        aim = self.aim() if self.goal else self.body.x
        total = abs(aim - self.start_x) or 1.0
        progress = max(0.0, min(1.0, 1 - abs(aim - self.body.x) / total))
        return {"status": self.status, "progress": progress, "confidence": 0.8}


def main():
    engine = cf.Project.load().engine()
    workflow = engine.instantiate(
        "Walk out of the bedroom into the hallway, go into the bathroom and stop at the sink."
    )
    print("stages:", ", ".join(f"{s['id']} {s['action']} {s['target']}" for s in workflow.stages))
    body = Body()
    executors = Executors(body)
    with cf.Session(engine, workflow, executors, latency=1, explain=True) as session:
        for step in range(80):
            outcome = session.step(step, body.observe())
            if outcome.decided and outcome.row != "otherwise_continue":
                print(f"step {step:2}  x={body.x:4.1f}  {outcome.row:<24} {outcome.text}")
            if outcome.stop:
                print(f"stopped at x={body.x:.1f} in the {room_at(body.x)}")
                return 0
            executors.act()
    print("the step budget ran out")
    return 1


if __name__ == "__main__":
    raise SystemExit(main())
