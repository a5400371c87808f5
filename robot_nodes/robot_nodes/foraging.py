"""Foraging controller core of one R2 robot (Mataric 1997, sections 5-6). No ROS.

The controller reads only what the robot has: its sensor bundle
(``sensors.schema.json``), its triangulated position fixes (~1 Hz, noisy), the
6-byte radio packets it receives and its clock (simulated seconds). It never
reads ground truth.

Basis behaviours: safe wandering with IR avoidance, dispersion (turning away
from a peer within ``sigma_interfere`` that the radio places there), searching
for pucks (gripper-tip IR), picking up, homing, dropping at home, going to a
stored puck location, sleeping at home at night (the clock and the known day
length decide) and resuming at day.

Foraging finite-state controller (section 6)::

    search --tip IR sees a puck--> approach --inner beam--> pickup --held--> home
    home --inside home--> drop --> backoff --> search | goto (stored location)
    goto --arrived / timeout--> search
    any --night--> (drop at home if carrying) night_home --inside home--> sleep --day--> search

Social layer: the six social conditions (``CONDITIONS``) are detected from
the robot's own estimated position and the positions/states its peers put in
every radio packet (``msgs_json.forage_radio``). On a condition's onset the current social
episode ends (its summed reinforcement is broadcast for the peers' vicarious
reinforcement), the :class:`~learner_nodes.social.Policy` picks a social
behaviour, and the controller performs it:

* yield: stop and wait, at least ``yield_min_s``, until the peer has left the range it was in when the
  condition fired (``sigma_observe`` for near, ``sigma_interfere`` for too near; max ``yield_max_s``);
* proceed: go on with the current behaviour, without the dispersion turn, for ``act_s``;
* broadcast: send a puck-location packet (the food last found), then proceed;
* store: keep the latest message from the peer: a puck location becomes the
  target after the next drop-off; an observed social behaviour is recorded
  for imitation (``Policy.observe``); then proceed.

The greedy policy answers None to every condition: the base controller
(dispersion, no radio use beyond the beacon) stays in charge.

Progress estimators deliver direct reinforcement to the most recently active
social behaviour while its episode is open (``credit_window_s``): grasping a
puck away from home and dropping one at home (+), losing a puck away from home
(-), a bump (-), and each ``progress_period_s`` while homing or going to a
stored location, the change of the estimated distance to the goal (+ when it
shrinks by more than ``progress_eps_m``, - when it grows by more). With
``interference_progress`` on, a second estimator does the same with the distance
to the nearest peer within ``sigma_interfere``: + when it grows, - when it
shrinks ("strict": also when it does not grow). It reads "compares the agent's
current state with its immediate goal" (section 6.2) as: inside interference
range the immediate goal is to get clear, which is what the base controller's
avoidance is for (section 6). The paper reuses the progress estimators of its
reference [31], the learned greedy forager; an interference estimator there is
a recollection that this project could not check against the text.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from enum import StrEnum

import numpy as np

from learner_nodes.social import CONDITIONS, Policy, one_of, ranged
from msgs_json.radio import RadioPacketError
from msgs_json import forage_radio as sr
from msgs_json.geometry import wrap_angle

#: what the interference time (``stats["interference_s"]``) is made of: IR avoidance, dispersion from a peer,
#: backing off after a bump or a stall, stopped to yield, and ticks with the bump strip pressed
INTERFERENCE = ("avoid", "disperse", "backoff", "yield", "contact")


class State(StrEnum):
    """The foraging FSM's states (a str: they travel in events and compare equal to their names)."""
    SEARCH = "search"
    APPROACH = "approach"
    PICKUP = "pickup"
    HOME = "home"
    DROP = "drop"
    BACKOFF = "backoff"
    GOTO = "goto"
    NIGHT_HOME = "night_home"
    SLEEP = "sleep"


#: the values each string option of :class:`ForagingParams` takes (its parameter's choices and its own check)
YIELD_UNTIL = ("range", "interfere")
BROADCAST_LOCATION = ("own", "food")
STORE_RECORDS = ("chosen", "heard")
STORE_LOCATIONS = ("puck", "any")
VICARIOUS_TARGET = ("interaction", "peer", "own")
VICARIOUS_PER = ("beacon", "signal")
INTERFERENCE_PROGRESS = ("off", "signed", "strict")
CONDITION_RANGES = ("exclusive", "nested")
#: "> 0" for a quantity that zero or less makes meaningless (a speed, a turn rate, a gain, a length the controller
#: divides by, the day): parameter ranges are closed, so its range starts here, 1e-3 of the unit (1 mm, 1 mm/s, ...)
MIN_POSITIVE = 1e-3
RADIO_MIN_PERIOD_S = 1.0  # the R2 radio: at most 1 packet/s


def nonneg(default: float):
    """A field in [0, inf): a duration, a distance or a threshold (0: off or at once), a gain."""
    return ranged(default, 0.0)


def positive(default: float):
    """A field that must be > 0: in [MIN_POSITIVE, inf)."""
    return ranged(default, MIN_POSITIVE)


@dataclass
class ForagingParams:
    """Every constant of the controller, SI units. Arena facts the robot is told at start come first.

    Each number's allowed range and each option's choices are in its field's metadata: the ROS parameter refuses
    anything else at start (README, "Robot parameters")."""

    home: tuple[float, float, float, float] = (0.0, 0.0, 1.2, 1.2)  # home region x0, y0, x1, y1, m
    arena: tuple[float, float] = (4.5, 3.6)   # arena width, height, m (for clamping targets)
    day_length_s: float = positive(300.0)     # day length, s (told at start; the robot uses its clock)
    night_length_s: float = nonneg(60.0)      # night length, s (0: always day)
    wheel_base_m: float = positive(0.26)      # for odometry between fixes, m
    robot_radius_m: float = positive(0.15)    # base radius, m
    # motion
    v_cruise: float = positive(0.22)          # wandering/homing speed, m/s
    v_slow: float = positive(0.06)            # approach/avoid speed, m/s
    w_max: float = positive(1.4)              # turn rate limit, rad/s
    k_heading: float = positive(2.0)          # heading gain, rad/s per rad
    wander_turn: float = nonneg(0.6)          # max random turn rate while wandering, rad/s
    wander_change_s: float = nonneg(2.0)      # how often the wander turn is redrawn, s
    ir_avoid_m: float = nonneg(0.22)          # top-IR range that triggers avoidance, m
    ir_slow_m: float = nonneg(0.32)           # top-IR range that slows the robot, m
    bump_backoff_s: float = nonneg(0.8)       # backing up after a bump (unless bump_backoff_m), a failed grasp, 2x a stall, s
    bump_backoff_m: float = nonneg(0.0)       # if > 0: a front bump backs the robot up this far instead, m
    #                                           (0.22, clearing the IR avoid range, was measured: no gain; README)
    stuck_s: float = nonneg(6.0)              # no displacement for this long while driving: escape, s
    avoid_commit_s: float = nonneg(0.0)       # after an IR avoidance turn, drive straight on this long (go round), s
    #                                           (0: the goal or the wander steers the robot back at once; preset
    #                                           "interference": 1.5)
    ir_latency_s: float = nonneg(0.0)         # reaction latency: IR avoidance acts on the top ring as read this long ago, s
    #                                           (IR sampling + control loop of the R2; the paper gives no figure;
    #                                           preset "interference": 0.3)
    # pucks
    puck_detect_m: float = nonneg(0.16)       # tip-IR range that signals a puck ahead, m
    finger_length_m: float = nonneg(0.11)     # gripper tips ahead of the base front (top IR ring), m
    puck_margin_m: float = nonneg(0.08)       # top IR must be clear this much beyond the tip reading, m
    approach_cooldown_s: float = nonneg(3.0)  # no new approach for this long after a failed one, s
    pickup_timeout_s: float = nonneg(3.0)     # give up a grasp after, s
    approach_timeout_s: float = nonneg(6.0)   # give up an approach after, s
    hold_force_n: float = nonneg(1.0)         # finger force above which a puck is held, N
    drop_backoff_s: float = nonneg(2.0)       # reverse after a drop, s
    drop_timeout_s: float = nonneg(4.0)       # give up a drop that the gripper does not confirm after, s
    backoff_speed_factor: float = positive(1.5)  # reverse at this times v_slow while backing off (drop, bump)
    drop_turn_s: float = nonneg(2.0)          # turn after backing off, s
    home_margin_m: float = nonneg(0.25)       # drop/sleep this far inside the home region, m
    goto_radius_m: float = nonneg(0.35)       # a stored location is reached within this, m
    goto_timeout_s: float = nonneg(40.0)      # give up a stored location after, s
    local_search_s: float = nonneg(30.0)      # search around a reached stored location for, s
    local_search_radius_m: float = nonneg(0.6)  # ... staying within this of it, m
    local_search_turn_gain: float = nonneg(2.0)  # ... with the wander turn rate times this
    local_search_speed: float = ranged(0.6, MIN_POSITIVE, 1.0)  # ... at this fraction of the cruise speed
    local_search_on_goto_approach: bool = True  # a puck met on the way to a stored location starts the local search too
    # social conditions
    sigma_observe: float = positive(1.2)      # observing range (centre distance), m
    sigma_interfere: float = positive(0.6)    # interference range (centre distance), m
    moving_speed: float = nonneg(0.04)        # "moving" flag threshold on the speed, m/s
    moving_toward: bool = False               # conditions: a peer is "moving" only while it comes toward me at > moving_speed
    #                                           (its displacement between its last two radio positions, projected on
    #                                           the line to me; a peer moving away or across counts as stopped: it is
    #                                           not coming into my path. Measured: no gain, analysis.md)
    peer_timeout_s: float = nonneg(3.0)       # forget a peer not heard from for, s
    peer_extrapolate: bool = False            # a peer is where its last radio position, moved on at its radio velocity, puts it
    #                                           (the velocity from its last two packets; off: where its last packet
    #                                           said, up to a radio period old, as in every committed result)
    peer_extrapolate_max_s: float = nonneg(1.5)  # ... carried on for at most this long after the packet, s
    condition_refractory_s: float = nonneg(8.0)  # same condition with the same peer not re-fired within, s
    condition_ranges: str = one_of(  # a peer leaving sigma_interfere: "exclusive" fires near, "nested" does not
        "exclusive", CONDITION_RANGES)
    #                                           "exclusive": near = between sigma_interfere and sigma_observe, so a
    #                                           peer that leaves sigma_interfere makes "near" true, an onset that
    #                                           ends the episode (every committed result); "nested": within
    #                                           sigma_interfere is within sigma_observe too (the paper's "within
    #                                           observation range"), so leaving sigma_interfere with the same
    #                                           moving flag makes no condition true and fires nothing
    social_at_night: bool = False             # social conditions while going home / asleep at night
    # social behaviours and credit
    yield_max_s: float = nonneg(5.0)          # longest yield, s
    yield_min_s: float = nonneg(2.0)          # a yield stops the robot at least this long (no peer involved: this long), s
    yield_until: str = one_of("range", YIELD_UNTIL)  # yield until the peer leaves the "range" it fired in, or "interfere" range
    yield_bump_reflex: bool = False           # a yielder that is bumped backs off / turns away (the bump reflex)
    #                                           as the R2's bump strip would make it; off: it stands still while it
    #                                           is pushed, as in every committed result
    act_s: float = nonneg(5.0)                # proceed/broadcast/store: dispersion suppressed for, s
    credit_window_s: float = nonneg(10.0)     # direct reinforcement goes to the last social behaviour for, s
    progress_period_s: float = nonneg(1.0)    # distance-progress estimator period, s
    progress_eps_m: float = nonneg(0.05)      # distance change counted as progress/regress, m
    bump_regress: bool = True                 # a bump is a regress signal
    interference_progress: str = one_of(  # inside sigma_interfere, getting clear of the nearest peer is progress
        "off", INTERFERENCE_PROGRESS)
    #                                           each progress period: "signed" + when the distance grew by more than
    #                                           progress_eps_m, - when it shrank by more; "strict" also - when it
    #                                           did not grow; "off": no such estimator (every committed default)
    food_memory_s: float = nonneg(120.0)      # broadcast_location "food": how long a found puck location is worth sending, s
    broadcast_location: str = one_of(  # what broadcast sends: "own" position estimate, or "food" last found (else own)
        "own", BROADCAST_LOCATION)
    store_records: str = one_of(  # observations for imitation: only when store is "chosen", or every report "heard"
        "chosen", STORE_RECORDS)
    store_without_peer: bool = True           # store with no peer involved keeps the latest message heard from anyone
    message_memory_s: float = nonneg(30.0)    # store keeps a peer's puck message only if it was heard this recently, s
    store_dedup: bool = True                  # a puck message stored once is not stored (and credited) again
    store_locations: str = one_of(  # what a store keeps as the next trip's goal: a "puck" message's location
        "puck", STORE_LOCATIONS)
    #                                           only, or "any" message's (a beacon's: where its sender was)
    vicarious_target: str = one_of(  # V: which peer reports reach which cell (interaction, peer or own)
        "interaction", VICARIOUS_TARGET)
    #                                           "interaction": a peer's progress/regress while I interact with it, to
    #                                           my own behaviour; "peer": a peer's episode report, to A(peer's c,
    #                                           peer's b); "own": a peer's episode report, to my behaviour with it
    vicarious_window_s: float = nonneg(20.0)  # "interaction"/"own": my episode with that peer must have begun this recently, s
    vicarious_after_s: float = nonneg(5.0)    # "interaction": a peer's signals still count this long after the episode, s
    vicarious_per: str = one_of("beacon", VICARIOUS_PER)  # "interaction": one V per beacon (its net signals' sign)
    #                                           or one per net "signal" the beacon reports (V(t) per reinforcement)
    info_credit: bool = True                  # a used stored location credits store (D) and its broadcaster (V, by radio)
    imitation_credit: bool = True             # an imitated behaviour's net outcome credits the store that recorded it (D)
    imitation_window_s: float = nonneg(60.0)  # a recorded observation can earn that credit for this long, s
    # radio
    radio_period_s: float = ranged(1.0, RADIO_MIN_PERIOD_S)  # at most one packet per this, s (the world enforces 1 Hz)
    radio_margin_s: float = nonneg(0.001)     # slack against float time, s

    def __post_init__(self):
        for f in fields(self):  # the string options: the choices their parameters declare
            choices = f.metadata.get("choices")
            if choices and getattr(self, f.name) not in choices:
                said = " or ".join((", ".join(map(repr, choices[:-1])), repr(choices[-1])))
                raise ValueError(f"{f.name} must be {said}, got {getattr(self, f.name)!r}")
        if not 0 <= self.yield_min_s <= self.yield_max_s:
            raise ValueError("need 0 <= yield_min_s <= yield_max_s")
        if not 0 < self.sigma_interfere < self.sigma_observe:
            raise ValueError("need 0 < sigma_interfere < sigma_observe")
        if self.radio_period_s < RADIO_MIN_PERIOD_S:
            raise ValueError("the R2 radio allows at most 1 packet/s: radio_period_s >= 1")

    @classmethod
    def from_arena_config(cls, cfg: dict, **overrides) -> "ForagingParams":
        """What a robot is told at start: home, arena size, day/night lengths, wheel base."""
        a, r, dn = cfg.get("arena", {}), cfg.get("robot", {}), cfg.get("day_night", {})
        kw = {}
        if "home" in a:
            kw["home"] = tuple(a["home"])
        if "width" in a and "height" in a:
            kw["arena"] = (a["width"], a["height"])
        if "day_length" in dn:
            kw["day_length_s"] = float(dn["day_length"])
        if "night_length" in dn:
            kw["night_length_s"] = float(dn["night_length"])
        if "wheel_base" in r:
            kw["wheel_base_m"] = float(r["wheel_base"])
        if "radius" in r:
            kw["robot_radius_m"] = float(r["radius"])
        kw.update(overrides)
        return cls(**kw)


@dataclass
class Action:
    """One control tick's output."""

    v: float = 0.0                 # forward speed, m/s
    w: float = 0.0                 # turn rate, rad/s (CCW +)
    gripper: dict | None = None    # gripper_command payload, only when it changes
    radio_tx: bytes | None = None  # one 6-byte packet, at most 1 per radio_period_s
    events: list = field(default_factory=list)  # experiment_event dicts
    behaviour: str = "search"      # FSM state (plus ":<social>" while a social behaviour acts)



class ForagingController:
    """One robot's controller. ``step`` once per control tick (10 Hz)."""

    def __init__(self, robot_id: int, params: ForagingParams | None = None,
                 rng: np.random.Generator | None = None, policy: Policy | None = None):
        self.id = int(robot_id)
        self.p = params or ForagingParams()
        self.rng = rng if rng is not None else np.random.default_rng(robot_id)
        self.policy = policy
        p = self.p
        hx0, hy0, hx1, hy1 = p.home
        self.home_c = ((hx0 + hx1) / 2.0, (hy0 + hy1) / 2.0)
        # pose estimate (fix + odometry)
        self.x = self.y = self.th = None
        self.t_prev: float | None = None
        self.v_est = 0.0
        # FSM
        self.state = "search"
        self.t_state = 0.0
        self.carrying = False
        self.delivered = 0
        self.stored_target: tuple[float, float] | None = None
        self.stored_meta: tuple[str, int] | None = None   # (condition it was stored under, broadcaster id)
        self.stored_msg: tuple[int, float] | None = None  # (sender, time heard) of the stored puck message
        self.goto_target: tuple[float, float] | None = None
        self.goto_meta: tuple | None = None  # (c stored under, broadcaster, t0, (x, y)) of the stored location in use
        self.last_broadcast: tuple[str, float] | None = None  # (condition, t) of my latest broadcast
        self.imitation_src: dict[str, tuple[str, str, float]] = {}  # c -> (b observed, c it was stored under, t)
        self.r_since = 0  # net direct signals since my last beacon (the beacon's reinforcement byte)
        self.food_seen: tuple[float, float, float] | None = None  # x, y, t of the last grasp away from home
        self.grip_cmd: dict | None = None
        self._held_now = False
        self.no_approach_until = -1e9
        self.local_search: tuple[float, float, float] | None = None  # x, y, until
        self.wander_w = 0.0
        self.t_wander = -1e9
        self.backoff_until = -1e9
        self.backoff_w = 0.0
        self.avoid_until = -1e9
        self.stuck_ref: tuple[float, float, float] | None = None
        self._ir_hist: list[tuple[float, list]] = []  # (t, top IR ring) not yet older than ir_latency_s
        self._ir_seen: list | None = None  # the top IR ring the avoidance reflex acts on this tick
        # peers: id -> dict(x, y, moving, carrying, at_home, asleep, behaviour, t)
        self.peers: dict[int, dict] = {}
        self.last_msg: dict[int, tuple] = {}
        self.last_heard: dict[int, tuple] = {}  # peer -> (is a puck message, the location it specifies, t)
        self.peer_class: dict[int, str | None] = {}
        self.last_fired: dict[tuple[str, int], float] = {}
        # social episode
        self.episode: dict | None = None
        self.recent_eps: list[tuple] = []  # (condition, behaviour, peer, t0) of the last episodes
        self.episode_end: dict[int, float] = {}  # peer -> when my last episode with it ended
        # progress estimator
        self.t_progress = 0.0
        self.goal_dist: float | None = None
        self.interf_dist: tuple[int, float] | None = None  # (peer, distance) the interference estimator compares with
        # radio
        self.t_tx = -1e9
        self.tx_queue: list[bytes] = []
        self.beacon_seq = 0
        self.stats = {"radio_rx": 0, "radio_bad": 0, "conditions": {c: 0 for c in CONDITIONS},
                      "choices": {}, "grasps": 0, "drops": 0, "lost": 0, "bumps": 0, "direct_plus": 0,
                      "direct_minus": 0, "vicarious": 0, "observed": 0, "stored_locations": 0,
                      "peer_plus": 0, "peer_minus": 0, "info_used": 0, "info_paid": 0, "credit_rx": 0,
                      "imitation_credit": 0,
                      "interference_s": {k: 0.0 for k in INTERFERENCE}}
        self._imode: str | None = None  # what took the wheels this tick, if it was interference
        self._events: list[dict] = []
        self.t = 0.0

    # ================================================================ API
    def step(self, t: float, sensors: dict, position: dict | None,
             radio_rx: list[tuple[int, bytes]] | None = None) -> Action:
        """One control tick at simulated time ``t`` (s).

        ``sensors``: this robot's sensor bundle; ``position``: a fix
        ``{"x","y","theta",...}`` that arrived this tick or None;
        ``radio_rx``: (sender id, 6-byte packet) received this tick.
        """
        dt = 0.0 if self.t_prev is None else min(max(float(t) - self.t_prev, 0.0), 0.5)
        self.t = t = float(t)
        self._events = []
        self._imode = None
        self._update_pose(t, sensors, position)
        self._ir_delay(t, sensors)
        for sender, data in radio_rx or ():
            self._on_packet(t, sender, data)
        for pid in [k for k, v in self.peers.items() if t - v["t"] > self.p.peer_timeout_s]:
            del self.peers[pid]
            self.peer_class.pop(pid, None)
        night = not self.is_day(t)
        bump = any(sensors.get("bump", ()))
        if bump:
            self.stats["bumps"] += 1
        self._progress(t, sensors, bump)
        if not night or self.p.social_at_night:
            self._detect_conditions(t)
        self._close_episode_if_due(t)
        self._held_now = self._holding(sensors)
        v, w = self._fsm(t, sensors, night, bump)
        if bump:
            self._imode = "contact"
        if self._imode is not None:
            self.stats["interference_s"][self._imode] += dt
        act = Action(v=v, w=w, events=self._events)
        act.behaviour = self.state + (f":{self.episode['b']}" if self._acting(t) else "")
        grip = self._gripper_wanted()
        if grip != self.grip_cmd:
            self.grip_cmd = grip
            act.gripper = dict(grip)
        act.radio_tx = self._radio(t)
        self.v_est = v
        return act

    def new_epoch(self, t: float) -> None:
        """The clock restarted or jumped (a new simulator): restart every timer, rate limit and window at ``t``.

        What was learned lives in the policy and is kept; so is the stored location (a place, not a time). Peers,
        messages, open episodes and pending credit belong to the old clock and are dropped."""
        t = float(t)
        self.t = t
        self.t_prev = None
        self.t_state = self.t_progress = t
        self.t_wander = self.t_tx = self.no_approach_until = self.backoff_until = self.avoid_until = -1e9
        self.stuck_ref = self.local_search = self.food_seen = self.goal_dist = self.interf_dist = None
        self.episode = self.goto_meta = self.last_broadcast = self.stored_msg = None
        self.stored_meta = None  # the stored place's credit belongs to the old clock
        for d in (self.peers, self.peer_class, self.last_msg, self.last_heard, self.last_fired, self.episode_end,
                  self.imitation_src):
            d.clear()
        self.recent_eps = []
        self.tx_queue = []
        self._ir_hist = []
        self.r_since = 0

    def _ir_delay(self, t: float, sensors: dict) -> None:
        """The avoidance reflex's reaction latency: it acts on the top IR ring as read ``ir_latency_s`` ago."""
        if self.p.ir_latency_s <= 0:
            self._ir_seen = None
            return
        h = self._ir_hist
        h.append((t, sensors.get("ir") or [9.0] * 8))
        while len(h) > 1 and h[1][0] <= t - self.p.ir_latency_s + 1e-9:
            h.pop(0)
        self._ir_seen = h[0][1]

    def is_day(self, t: float) -> bool:
        """Day from the clock and the known day/night lengths (day first, from t = 0)."""
        p = self.p
        if p.night_length_s <= 0:
            return True
        return (t % (p.day_length_s + p.night_length_s)) < p.day_length_s

    # ============================================================ sensing
    def _update_pose(self, t: float, sensors: dict, position: dict | None) -> None:
        if self.t_prev is not None and self.x is not None:
            dt = min(max(t - self.t_prev, 0.0), 0.5)
            ws = sensors.get("wheel_speed") or (0.0, 0.0)
            vl, vr = float(ws[0]), float(ws[1])
            v, w = (vl + vr) / 2.0, (vr - vl) / self.p.wheel_base_m
            self.x += v * math.cos(self.th) * dt
            self.y += v * math.sin(self.th) * dt
            self.th = wrap_angle(self.th + w * dt)
            self.v_est = v
        self.t_prev = t
        if position is not None:
            try:
                x, y, th = float(position["x"]), float(position["y"]), float(position["theta"])
            except (KeyError, TypeError, ValueError):
                return
            if all(map(math.isfinite, (x, y, th))):
                self.x, self.y, self.th = x, y, th

    @property
    def has_pose(self) -> bool:
        return self.x is not None

    def at_home(self, margin: float = 0.0) -> bool:
        if not self.has_pose:
            return False
        x0, y0, x1, y1 = self.p.home
        return x0 + margin <= self.x <= x1 - margin and y0 + margin <= self.y <= y1 - margin

    def _state_byte(self) -> int:
        beh = self.episode["b"] if self._acting(self.t) else None
        moving = abs(self.v_est) > self.p.moving_speed
        return sr.encode_state(beh, moving, self.carrying, self.at_home(), self.state == "sleep")

    # ============================================================== radio
    def _on_packet(self, t: float, sender: int, data) -> None:
        self.stats["radio_rx"] += 1
        try:
            name, snd, f = sr.unpack(data)
        except RadioPacketError:
            self.stats["radio_bad"] += 1
            return
        if name not in (sr.BEACON, sr.PUCK, sr.SOCIAL, sr.CREDIT) or snd == self.id:
            return
        st = sr.decode_state(int(f["state"]))
        st.update(x=float(f["x"]), y=float(f["y"]), t=t)
        before = self.peers.get(snd)
        st["toward"] = self._approach_speed(before, st)
        st["vel"] = self._peer_velocity(before, st)
        self.peers[snd] = st
        if name == sr.PUCK:
            self.last_heard[snd] = (True, (float(f["puck_x"]), float(f["puck_y"])), t)
        else:
            self.last_heard[snd] = (False, (float(f["x"]), float(f["y"])), t)
        if name == sr.PUCK:
            self.last_msg[snd] = ("puck", (float(f["puck_x"]), float(f["puck_y"])), t)
            if self.is_day(t) or self.p.social_at_night:
                self._fire(t, "receiving_message", snd)
        elif name == sr.BEACON:
            r = int(f["reinforcement"])
            if r != 0 and self.p.vicarious_target == "interaction":
                for _ in range(abs(r) if self.p.vicarious_per == "signal" else 1):
                    self._vicarious_interaction(t, snd, 1 if r > 0 else -1)
        elif name == sr.CREDIT:
            if int(f["to"]) == self.id and self.last_broadcast is not None:
                self.stats["credit_rx"] += 1
                sign = 1 if int(f["outcome"]) > 0 else -1
                self._vicarious(t, self.last_broadcast[0], "broadcast", sign)
        elif name == sr.SOCIAL:
            try:
                c, b = sr.decode_episode(int(f["episode"]))
            except ValueError:
                self.stats["radio_bad"] += 1
                return
            r = int(f["reinforcement"])
            self.last_msg[snd] = ("behaviour", (c, b), t)
            d = self._dist_to(st)
            if self.policy is not None and d is not None and d <= self.p.sigma_observe:
                if self.p.store_records == "heard":
                    self.policy.observe(c, b, t)
                    self.stats["observed"] += 1
                if r != 0 and self.p.vicarious_target != "interaction":
                    sign = 1 if r > 0 else -1
                    if self.p.vicarious_target == "peer":
                        self._vicarious(t, c, b, sign)
                    else:  # "own": share it with my own social behaviour in the interaction with that peer
                        mine = self._interaction_with(t, snd)
                        if mine:
                            self._vicarious(t, mine[0], mine[1], sign)

    def _approach_speed(self, before: dict | None, now: dict) -> float | None:
        """How fast a peer moved toward me between its last two radio positions, m/s (None: not known)."""
        if before is None or not self.has_pose or now["t"] - before["t"] <= 0:
            return None
        dx, dy = self.x - now["x"], self.y - now["y"]
        d = math.hypot(dx, dy)
        if d <= 0:
            return None
        return ((now["x"] - before["x"]) * dx + (now["y"] - before["y"]) * dy) / d / (now["t"] - before["t"])

    def _peer_velocity(self, before: dict | None, now: dict) -> tuple[float, float] | None:
        """A peer's velocity from its last two radio positions, m/s (None: not known, or they are too far apart
        in time to say how it moves now)."""
        if before is None or not 0 < now["t"] - before["t"] <= 2.5 * self.p.radio_period_s:
            return None
        dt = now["t"] - before["t"]
        return (now["x"] - before["x"]) / dt, (now["y"] - before["y"]) / dt

    def _peer_xy(self, peer: dict) -> tuple[float, float]:
        """Where I believe a peer is now: its last radio position, or with ``peer_extrapolate`` that position
        carried on at its radio velocity for the time since (at most ``peer_extrapolate_max_s``)."""
        vel = peer.get("vel")
        if not self.p.peer_extrapolate or vel is None:
            return peer["x"], peer["y"]
        lag = min(max(self.t - peer["t"], 0.0), self.p.peer_extrapolate_max_s)
        return peer["x"] + vel[0] * lag, peer["y"] + vel[1] * lag

    def _peer_moving(self, peer: dict) -> bool:
        """The peer is "moving" for the social conditions (its own flag; with ``moving_toward``, also toward me)."""
        if not self.p.moving_toward:
            return bool(peer["moving"])
        return bool(peer["moving"]) and (peer.get("toward") or 0.0) > self.p.moving_speed

    def _interaction_with(self, t: float, peer: int) -> tuple | None:
        """My latest social episode (c, b, peer, t0) with ``peer``, if it began within ``vicarious_window_s``."""
        return next((e for e in reversed(self.recent_eps)
                     if e[2] == peer and t - e[3] <= self.p.vicarious_window_s), None)

    def _vicarious_interaction(self, t: float, peer: int, sign: int) -> None:
        """A peer I interact with reported progress (+) or regress (-): shared with my behaviour in it.

        The interaction is my open episode with that peer, or my last one with it if it ended no more than
        ``vicarious_after_s`` ago (and began within ``vicarious_window_s``)."""
        ep = self.episode
        if ep is not None and ep["peer"] == peer:
            mine = (ep["c"], ep["b"])
        else:
            last = self._interaction_with(t, peer)
            end = self.episode_end.get(peer)
            if last is None or end is None or t - end > self.p.vicarious_after_s or end < last[3]:
                return
            mine = last
        self.stats["peer_plus" if sign > 0 else "peer_minus"] += 1
        self._vicarious(t, mine[0], mine[1], sign)

    def _vicarious(self, t: float, c: str, b: str, sign: int) -> None:
        if self.policy is not None and self.policy.reinforce(c, b, "vicarious", sign, t):
            self.stats["vicarious"] += 1

    def _radio(self, t: float) -> bytes | None:
        if t - self.t_tx < self.p.radio_period_s - self.p.radio_margin_s or not self.has_pose:
            return None
        self.t_tx = t
        if self.tx_queue:
            return self.tx_queue.pop(0)
        self.beacon_seq = (self.beacon_seq + 1) % 256
        r, self.r_since = int(max(-128, min(127, self.r_since))), 0
        return sr.pack(sr.BEACON, self.id, **self._prefix(), seq=self.beacon_seq, reinforcement=r)

    def _prefix(self) -> dict:
        return {"x": sr.clamp_pos(self.x), "y": sr.clamp_pos(self.y), "state": self._state_byte()}

    def _queue(self, pkt_fn) -> None:
        """Queue an event packet; the newest of each layout wins (one slot per layout)."""
        if not self.has_pose:
            return
        pkt = pkt_fn()
        self.tx_queue = [q for q in self.tx_queue if q[0] >> 4 != pkt[0] >> 4] + [pkt]

    # =================================================== social conditions
    def _dist_to(self, peer: dict) -> float | None:
        if not self.has_pose:
            return None
        px, py = self._peer_xy(peer)
        return math.hypot(px - self.x, py - self.y)

    def _detect_conditions(self, t: float) -> None:
        if not self.has_pose:
            return
        p = self.p
        for pid, peer in self.peers.items():
            d = self._dist_to(peer)
            if d <= p.sigma_interfere:
                cls = "too_near_" + ("moving" if self._peer_moving(peer) else "stopped")
            elif d <= p.sigma_observe:
                cls = "near_" + ("moving" if self._peer_moving(peer) else "stopped")
            else:
                cls = None
            prev = self.peer_class.get(pid)
            if cls != prev:
                self.peer_class[pid] = cls
                if cls is not None and not (p.condition_ranges == "nested" and prev == "too_" + cls):
                    self._fire(t, cls, pid)

    def _fire(self, t: float, condition: str, peer: int | None) -> None:
        key = (condition, -1 if peer is None else peer)
        last = self.last_fired.get(key)
        if last is not None and t - last < self.p.condition_refractory_s and condition != "finding_food":
            return
        self.last_fired[key] = t
        self.stats["conditions"][condition] += 1
        self._end_episode(t, "condition")
        b = self.policy.choose(condition, t) if self.policy is not None else None
        self.stats["choices"][f"{condition}:{b}"] = self.stats["choices"].get(f"{condition}:{b}", 0) + 1
        self._event(t, "social_condition", condition, b, detail={"peer": peer})
        if b is None:  # no social rule: the base controller (dispersion) stays in charge
            return
        self.recent_eps = self.recent_eps[-7:] + [(condition, b, peer, t)]
        self.episode = {"c": condition, "b": b, "peer": peer, "t0": t, "R": 0, "plus": 0, "minus": 0,
                        "act_until": t + (self.p.yield_max_s if b == "yield" else self.p.act_s)}
        if b == "broadcast":
            fx, fy = self._food_location(t)
            self.last_broadcast = (condition, t)
            self._queue(lambda: sr.pack(sr.PUCK, self.id, **self._prefix(),
                                        puck_x=sr.clamp_pos(fx), puck_y=sr.clamp_pos(fy)))
        elif b == "store":
            self._store(t, condition, peer)

    def _store(self, t: float, condition: str, peer: int | None) -> None:
        """Keep the latest message of ``peer`` (with no peer involved: the latest message heard from anyone).

        ``store_locations`` "puck": a puck message's location becomes the goal after the next drop-off, an
        episode report is recorded for imitation (store behaviour). "any": the one-message memory keeps the peer's
        latest message whatever it is, and every message specifies a location (a puck message the puck's, any
        other its sender's position; Mataric 1997, section 7: "it looks up the stored communication message ...
        and proceeds to the specified location"); a fresh episode report is recorded for imitation as well."""
        any_msg = self.p.store_locations == "any"
        latest = self.last_heard if any_msg else self.last_msg
        if peer is None:
            if not latest or not self.p.store_without_peer:
                return
            peer = max(latest, key=lambda k: latest[k][2])
        if any_msg:
            heard = self.last_heard.get(peer)
            if heard is not None:
                is_puck, loc, tm = heard
                self._keep_location(t, condition, peer if is_puck else None, peer, loc, tm)
            rep = self.last_msg.get(peer)
            if rep is not None and rep[0] == "behaviour":
                self._record_observation(t, condition, rep[1], rep[2])
            return
        if peer not in self.last_msg:
            return
        kind, val, tm = self.last_msg[peer]
        if kind == "puck":
            self._keep_location(t, condition, peer, peer, val, tm)
        else:
            self._record_observation(t, condition, val, tm)

    def _keep_location(self, t: float, condition: str, broadcaster: int | None, sender: int,
                       loc: tuple[float, float], tm: float) -> None:
        """The one-message memory takes a location heard at ``tm``, unless stale or already taken."""
        if t - tm > self.p.message_memory_s:
            return  # nothing recent to keep
        if self.p.store_dedup and self.stored_msg == (sender, tm):
            return  # that very message was stored already: storing it again records nothing new
        self.stored_target = loc
        self.stored_meta = (condition, broadcaster)
        self.stored_msg = (sender, tm)
        self.stats["stored_locations"] += 1

    def _record_observation(self, t: float, condition: str, cb: tuple[str, str], tm: float) -> None:
        """Store behaviour: a peer's episode report (c, b) of the last 10 peer timeouts, for imitation."""
        if t - tm > self.p.peer_timeout_s * 10:
            return
        self.policy.observe(cb[0], cb[1], t)
        self.stats["observed"] += 1
        self.imitation_src[cb[0]] = (cb[1], condition, t)

    def _info_outcome(self, t: float, sign: int) -> None:
        """A stored location in use paid (+1: a puck grasped) or failed (-1: none found in time).

        The store that kept it gets direct reinforcement; the broadcaster is told by radio (its vicarious
        reinforcement). A grasp with no stored location in use credits nothing."""
        meta = self.goto_meta
        if meta is None:
            return
        c_store, broadcaster, _, (gx, gy) = meta
        if sign > 0 and math.hypot(gx - self.x, gy - self.y) > self.p.goto_radius_m + self.p.local_search_radius_m:
            return  # a puck found elsewhere is not the stored location's doing
        self.goto_meta = None
        if not self.p.info_credit:
            return
        if sign > 0:
            self.stats["info_paid"] += 1
        if self.policy is not None:
            self.policy.reinforce(c_store, "store", "direct", sign, t)
        if broadcaster is not None:  # a sender's position (not a broadcast) has nobody to tell
            self._queue(lambda: sr.pack(sr.CREDIT, self.id, **self._prefix(), to=broadcaster, outcome=sign))

    def _food_location(self, t: float) -> tuple[float, float]:
        if (self.p.broadcast_location == "food" and self.food_seen is not None
                and t - self.food_seen[2] <= self.p.food_memory_s):
            return self.food_seen[0], self.food_seen[1]
        return self.x, self.y

    def _acting(self, t: float) -> bool:
        return self.episode is not None and t < self.episode["act_until"]

    def acting_episode(self) -> tuple[str, str, int | None, float] | None:
        """The social behaviour acting at the last tick: (condition, behaviour, peer, onset time), else None."""
        ep = self.episode
        if ep is None or not self._acting(self.t):
            return None
        return ep["c"], ep["b"], ep["peer"], ep["t0"]

    def _close_episode_if_due(self, t: float) -> None:
        if self.episode is not None and t - self.episode["t0"] >= self.p.credit_window_s:
            self._end_episode(t, "credit_window")

    def _end_episode(self, t: float, why: str) -> None:
        ep = self.episode
        if ep is None:
            return
        self.episode = None
        if ep["peer"] is not None:
            self.episode_end[ep["peer"]] = t
        r = int(max(-128, min(127, ep["R"])))
        src = self.imitation_src.get(ep["c"])
        detail = {"why": why, "duration_s": round(t - ep["t0"], 3), "peer": ep["peer"]}
        if (self.p.imitation_credit and src is not None and src[0] == ep["b"]
                and t - src[2] <= self.p.imitation_window_s and self.policy is not None):
            # the behaviour was the one recorded by a store: its outcome (if not 0) is the store's. Its direct
            # signals say what the outcome would be under other magnitudes (forage signals' magnitude search)
            detail["imitation"] = {"condition": src[1], "stored_s": src[2], "plus": ep["plus"], "minus": ep["minus"]}
            if r != 0:
                del self.imitation_src[ep["c"]]
                self.stats["imitation_credit"] += 1
                self.policy.reinforce(src[1], "store", "direct", 1 if r > 0 else -1, t)
        self._event(t, "social_episode_end", ep["c"], ep["b"], reinforcement=r, detail=detail)
        c, b = ep["c"], ep["b"]
        self._queue(lambda: sr.pack(sr.SOCIAL, self.id, **self._prefix(),
                                    episode=sr.encode_episode(c, b), reinforcement=r))

    def _direct(self, t: float, sign: int, what: str) -> None:
        self.stats["direct_plus" if sign > 0 else "direct_minus"] += 1
        self.r_since += sign
        ep = self.episode
        if ep is None or self.policy is None:
            return
        delta = self.policy.reinforce(ep["c"], ep["b"], "direct", sign, t)
        ep["R"] += delta
        if delta:
            ep["plus" if delta > 0 else "minus"] += 1

    # ================================================== progress estimator
    def _goal(self) -> tuple[float, float] | None:
        if self.state in ("home", "night_home"):
            return self.home_c
        if self.state == "goto" and self.goto_target is not None:
            return self.goto_target
        return None

    def _progress(self, t: float, sensors: dict, bump: bool) -> None:
        p = self.p
        if t - self.t_progress < p.progress_period_s:
            return
        self.t_progress = t
        if bump and p.bump_regress:
            self._direct(t, -1, "bump")
        if p.interference_progress != "off":
            self._interference_progress(t)
        goal = self._goal()
        if goal is None or not self.has_pose:
            self.goal_dist = None
            return
        d = math.hypot(goal[0] - self.x, goal[1] - self.y)
        if self.goal_dist is not None:
            if d < self.goal_dist - p.progress_eps_m:
                self._direct(t, +1, "closer")
            elif d > self.goal_dist + p.progress_eps_m:
                self._direct(t, -1, "further")
        self.goal_dist = d

    def _interference_progress(self, t: float) -> None:
        """The interference estimator: over each progress period that began with a peer within ``sigma_interfere``,
        getting away from the nearest one is progress (leaving the range too) and closing in on it regress
        ("strict": not getting away is regress too). The distance is my pose estimate against the peer's latest
        radio position; the peer nearest now, if within the range, is the next period's."""
        p = self.p
        if not self.has_pose:
            self.interf_dist = None
            return
        before = self.interf_dist
        if before is not None and before[0] in self.peers:
            d = self._dist_to(self.peers[before[0]])
            if d > before[1] + p.progress_eps_m:
                self._direct(t, +1, "peer_away")
            elif d < before[1] - p.progress_eps_m or p.interference_progress == "strict":
                self._direct(t, -1, "peer_closer")
        near = min(((self._dist_to(q), pid) for pid, q in self.peers.items()), default=None)
        self.interf_dist = (near[1], near[0]) if near is not None and near[0] <= p.sigma_interfere else None

    # ================================================================ FSM
    def _set_state(self, t: float, s: str) -> None:
        if s != self.state:
            self._event(t, "behaviour_switch", None, s, detail={"from": self.state})
            self.state, self.t_state = s, t
            self.goal_dist = None
            self.stuck_ref = None

    def _gripper_wanted(self) -> dict:
        if self.state == "pickup":  # close on the floor; lift only once the fingers feel the puck
            return {"grip": "close", "lift": "up" if self._held_now else "down"}
        if self.carrying and self.state in ("home", "night_home", "goto", "search", "approach"):
            return {"grip": "close", "lift": "up"}
        if self.state == "drop":
            return {"grip": "open", "lift": "down"}
        return {"grip": "open", "lift": "down"}

    def _holding(self, s: dict) -> bool:
        g = s.get("gripper") or {}
        force = g.get("force") or (0.0, 0.0)
        return min(force) > self.p.hold_force_n or (s.get("break_beam") or (False, False))[0] and g.get("position", 1) < 0.6

    def _fsm(self, t: float, s: dict, night: bool, bump: bool) -> tuple[float, float]:
        """One tick of the foraging FSM: the checks every state shares, then the current state's step."""
        self._check_carrying(t, s)
        self._day_and_night(t, night)
        held = self._hold_for_yield(t)
        if held is not None:
            if self.p.yield_bump_reflex:  # a yielder that is hit still backs off from the robot that hit it
                return self._bump_reflex(t, s, bump) or held
            return held
        step = self._STEPS.get(self.state)
        if step is None:
            self._set_state(t, State.SEARCH)
            return 0.0, 0.0
        return step(self, t, s, night, bump)

    def _check_carrying(self, t: float, s: dict) -> None:
        """A puck lost on the way."""
        if self.carrying and self.state not in (State.PICKUP, State.DROP) and not self._holding(s):
            self.carrying = False
            self.stats["lost"] += 1
            self._event(t, "puck_lost", None, self.state)
            if not self.at_home():
                self._direct(t, -1, "lost")
            if self.state == State.HOME:
                self._set_state(t, State.SEARCH)

    def _day_and_night(self, t: float, night: bool) -> None:
        p = self.p
        if night and self.state not in (State.NIGHT_HOME, State.SLEEP, State.DROP, State.BACKOFF, State.PICKUP):
            self._set_state(t, State.NIGHT_HOME)
            self.goto_meta = None  # a trip cut short by the night says nothing about the location
        if self.goto_meta is not None and t - self.goto_meta[2] > p.goto_timeout_s + p.local_search_s:
            self._info_outcome(t, -1)
        if not night and self.state in (State.NIGHT_HOME, State.SLEEP):
            self._set_state(t, State.HOME if self.carrying else State.SEARCH)

    def _hold_for_yield(self, t: float) -> tuple[float, float] | None:
        """While yielding: stopped (0, 0) at least ``yield_min_s`` and until the peer has left the range it
        was in when the condition fired; None when the robot is not yielding (any more)."""
        p = self.p
        if not (self._acting(t) and self.episode["b"] == "yield"
                and self.state not in (State.PICKUP, State.DROP, State.SLEEP)):
            return None
        peer = self.peers.get(self.episode["peer"]) if self.episode["peer"] is not None else None
        d = self._dist_to(peer) if peer is not None else None
        if t - self.episode["t0"] < p.yield_min_s:
            self._imode = "yield"
            return 0.0, 0.0
        near = self.episode["c"] in ("near_stopped", "near_moving") and p.yield_until == "range"
        rng = p.sigma_observe if near else p.sigma_interfere
        if d is None or d > rng:
            self.episode["act_until"] = t  # the way is clear
            return None
        self._imode = "yield"
        return 0.0, 0.0

    def _step_search(self, t: float, s: dict, night: bool, bump: bool) -> tuple[float, float]:
        return self._search(t, s, bump)

    def _step_approach(self, t: float, s: dict, night: bool, bump: bool) -> tuple[float, float]:
        return self._approach(t, s, bump)

    def _step_pickup(self, t: float, s: dict, night: bool, bump: bool) -> tuple[float, float]:
        p = self.p
        if self._holding(s) and (s.get("gripper") or {}).get("height", 0) > 0.8:
            self.carrying = True
            self.stats["grasps"] += 1
            self._event(t, "puck_grasped", None, "pickup")
            self._set_state(t, State.HOME)
            if not self.at_home():
                self._info_outcome(t, +1)
                self.food_seen = (self.x, self.y, t) if self.has_pose else None
                self._direct(t, +1, "grasp")
                self._fire(t, "finding_food", None)
        elif t - self.t_state > p.pickup_timeout_s:
            self._set_state(t, State.BACKOFF)
            self.backoff_until = t + p.bump_backoff_s
            self.backoff_w = float(self.rng.choice((-1.0, 1.0))) * p.w_max
        return 0.0, 0.0

    def _step_home(self, t: float, s: dict, night: bool, bump: bool) -> tuple[float, float]:
        """Homing, by day with a puck or at night to sleep."""
        if self.at_home(self.p.home_margin_m):
            if self.carrying:
                self._set_state(t, State.DROP)
                return 0.0, 0.0
            if self.state == State.NIGHT_HOME:
                self._set_state(t, State.SLEEP)
                return 0.0, 0.0
            self._set_state(t, State.SEARCH)
        return self._drive_to(t, s, self.home_c, bump)

    def _step_drop(self, t: float, s: dict, night: bool, bump: bool) -> tuple[float, float]:
        p = self.p
        g = s.get("gripper") or {}
        if g.get("position", 0) > 0.8 and g.get("height", 1) < 0.2:
            if self.carrying:
                self.carrying = False
                self.delivered += 1
                self.stats["drops"] += 1
                self._event(t, "puck_dropped", None, "drop", detail={"delivered": self.delivered})
                self._direct(t, +1, "drop")
            self._set_state(t, State.BACKOFF)
            self.backoff_until = t + p.drop_backoff_s
            self.backoff_w = float(self.rng.choice((-1.0, 1.0))) * p.w_max
        elif t - self.t_state > p.drop_timeout_s:
            self._set_state(t, State.BACKOFF)
            self.backoff_until = t + p.drop_backoff_s
        return 0.0, 0.0

    def _step_backoff(self, t: float, s: dict, night: bool, bump: bool) -> tuple[float, float]:
        p = self.p
        if t < self.backoff_until:
            return -p.v_slow * p.backoff_speed_factor, 0.0
        if t < self.backoff_until + p.drop_turn_s:
            return 0.0, self.backoff_w or p.w_max
        if night:
            self._set_state(t, State.NIGHT_HOME)
        elif self.carrying:
            self._set_state(t, State.HOME)
        elif self.stored_target is not None:
            self.goto_target, self.stored_target = self.stored_target, None
            self.goto_meta = (*self.stored_meta, t, self.goto_target) if self.stored_meta else None
            self.stored_meta = None
            if self.goto_meta:
                self.stats["info_used"] += 1
            self._set_state(t, State.GOTO)
        else:
            self._set_state(t, State.SEARCH)
        return 0.0, 0.0

    def _step_goto(self, t: float, s: dict, night: bool, bump: bool) -> tuple[float, float]:
        """To a stored puck location (after a drop-off), then a local search around it."""
        p = self.p
        if self.goto_target is None or not self.has_pose:
            self._set_state(t, State.SEARCH)
            return 0.0, 0.0
        if math.hypot(self.goto_target[0] - self.x, self.goto_target[1] - self.y) < p.goto_radius_m:
            # arrived: search around the stored location for a while
            self.local_search = (self.goto_target[0], self.goto_target[1], t + p.local_search_s)
            self.goto_target = None
            self._set_state(t, State.SEARCH)
            return 0.0, 0.0
        if t - self.t_state > p.goto_timeout_s:
            self.goto_target = None
            self._info_outcome(t, -1)
            self._set_state(t, State.SEARCH)
            return 0.0, 0.0
        if self._puck_ahead(s):  # food on the way: search around the stored location after this puck
            if p.local_search_on_goto_approach:
                self.local_search = (self.goto_target[0], self.goto_target[1], t + p.local_search_s)
            self._set_state(t, State.APPROACH)
            return 0.0, 0.0
        return self._drive_to(t, s, self.goto_target, bump)

    def _step_sleep(self, t: float, s: dict, night: bool, bump: bool) -> tuple[float, float]:
        return 0.0, 0.0

    #: the FSM as a table: state -> its step
    _STEPS = {State.SEARCH: _step_search, State.APPROACH: _step_approach, State.PICKUP: _step_pickup,
              State.HOME: _step_home, State.NIGHT_HOME: _step_home, State.DROP: _step_drop,
              State.BACKOFF: _step_backoff, State.GOTO: _step_goto, State.SLEEP: _step_sleep}

    # ----------------------------------------------------------- behaviours
    def _puck_ahead(self, s: dict) -> bool:
        if self.carrying or self.at_home():
            return False
        tips = s.get("ir_gripper") or (9.0, 9.0)
        ir = s.get("ir") or [9.0] * 8
        if min(tips) >= self.p.puck_detect_m or self.t < self.no_approach_until:
            return False
        # the top IR does not see the low pucks: something the tips see that the top front IR (mounted
        # finger_length further back) does not see at the same place is a puck, not a wall or a robot
        return min(ir[0], ir[1], ir[7]) > min(tips) + self.p.finger_length_m + self.p.puck_margin_m

    def _bump_reflex(self, t: float, s: dict, bump: bool) -> tuple[float, float] | None:
        """The bump strip's reflex: a front bump backs the robot off (turning away from the side that was hit), a
        bump from the side or back sets the turn only; the back-off command while it lasts, else None."""
        p = self.p
        if bump:
            b = s.get("bump")
            front = b[0] or b[1] or b[7]
            self.backoff_until = t + self._bump_backoff_time()
            left = b[1] or b[2] or b[3]
            self.backoff_w = -p.w_max if left else p.w_max
            if not front:
                self.backoff_until = t  # hit from the side/back: just turn away
        if t < self.backoff_until:
            self._imode = "backoff"
            return -p.v_slow * p.backoff_speed_factor, self.backoff_w * 0.5
        return None

    def _avoid(self, t: float, s: dict, bump: bool) -> tuple[float, float] | None:
        """IR avoidance and bump escape; None when nothing is near."""
        p = self.p
        reflex = self._bump_reflex(t, s, bump)
        if reflex is not None:
            return reflex
        ir = self._ir_seen or s.get("ir") or [9.0] * 8
        front = min(ir[0], ir[1], ir[7])
        if front < p.ir_avoid_m:
            left, right = min(ir[1], ir[2]), min(ir[7], ir[6])
            turn = -p.w_max if left < right else p.w_max
            self._imode = "avoid"
            self.avoid_until = t + p.avoid_commit_s
            return 0.0, turn
        if t < self.avoid_until:  # go around: clear the obstacle before the goal or the wander steers back
            self._imode = "avoid"
            return p.v_cruise * 0.5, 0.0
        if min(ir[1], ir[7]) < p.ir_slow_m * 0.8:
            self._imode = "avoid"
            return p.v_slow, (-0.8 if ir[1] < ir[7] else 0.8)
        return None

    def _bump_backoff_time(self) -> float:
        """How long the bump reflex reverses: ``bump_backoff_m`` at the back-off speed, else ``bump_backoff_s``."""
        p = self.p
        return p.bump_backoff_m / (p.backoff_speed_factor * p.v_slow) if p.bump_backoff_m > 0 else p.bump_backoff_s

    def _peer_avoid(self, t: float) -> tuple[float, float] | None:
        """Dispersion: turn away from the nearest peer within sigma_interfere (base behaviour)."""
        if self._acting(t) or not self.has_pose:
            return None
        best = None
        for peer in self.peers.values():
            d = self._dist_to(peer)
            if d <= self.p.sigma_interfere and (best is None or d < best[0]):
                best = (d, peer)
        if best is None:
            return None
        px, py = self._peer_xy(best[1])
        away = math.atan2(self.y - py, self.x - px)
        err = wrap_angle(away - self.th)
        if abs(err) > math.pi / 2:
            self._imode = "disperse"
            return self.p.v_slow * 0.5, math.copysign(self.p.w_max, err)
        return None

    def _stuck_escape(self, t: float) -> None:
        if not self.has_pose:
            return
        if self.stuck_ref is None or math.hypot(self.x - self.stuck_ref[0], self.y - self.stuck_ref[1]) > 0.1:
            self.stuck_ref = (self.x, self.y, t)
        elif t - self.stuck_ref[2] > self.p.stuck_s:
            self.backoff_until = t + self.p.bump_backoff_s * 2
            self.backoff_w = float(self.rng.choice((-1.0, 1.0))) * self.p.w_max
            self.stuck_ref = None

    def _search(self, t: float, s: dict, bump: bool) -> tuple[float, float]:
        p = self.p
        if self._puck_ahead(s):
            self._set_state(t, "approach")
            return p.v_slow, 0.0
        self._stuck_escape(t)
        a = self._avoid(t, s, bump) or self._peer_avoid(t)
        if a is not None:
            return a
        if t - self.t_wander > p.wander_change_s:
            self.t_wander = t
            self.wander_w = float(self.rng.uniform(-p.wander_turn, p.wander_turn))
        v, w = p.v_cruise, self.wander_w
        ls = self.local_search
        if ls is not None and self.has_pose:
            if t > ls[2]:
                self.local_search = None
                self._info_outcome(t, -1)
            elif math.hypot(ls[0] - self.x, ls[1] - self.y) > p.local_search_radius_m:  # steer back
                err = wrap_angle(math.atan2(ls[1] - self.y, ls[0] - self.x) - self.th)
                w = max(-p.w_max, min(p.w_max, p.k_heading * err))
                return p.v_cruise * max(0.2, math.cos(err)), w
            else:  # inside the area: slower, with tighter random turns, to cover it
                v, w = p.v_cruise * p.local_search_speed, w * p.local_search_turn_gain
        if self.at_home() and self.has_pose:  # leave home: steer away from its centre
            away = math.atan2(self.y - self.home_c[1], self.x - self.home_c[0])
            w = max(-p.w_max, min(p.w_max, p.k_heading * wrap_angle(away - self.th)))
        return v, w

    def _approach(self, t: float, s: dict, bump: bool) -> tuple[float, float]:
        p = self.p
        if (s.get("break_beam") or (False, False))[0]:
            self._set_state(t, "pickup")
            return 0.0, 0.0
        tips = s.get("ir_gripper") or (9.0, 9.0)
        ir = s.get("ir") or [9.0] * 8
        lost = min(tips) >= p.puck_detect_m + 0.05 and not (s.get("break_beam") or (False, False))[1]
        if t - self.t_state > p.approach_timeout_s or bump or lost or min(ir[0], ir[1], ir[7]) < p.ir_avoid_m * 0.7:
            self.no_approach_until = t + p.approach_cooldown_s
            self._set_state(t, "search")
            return (-p.v_slow, 0.0) if bump else (0.0, 0.0)
        diff = tips[0] - tips[1]  # left further than right: puck to the right
        w = max(-0.8, min(0.8, -4.0 * diff))
        return p.v_slow, w

    def _drive_to(self, t: float, s: dict, goal: tuple[float, float], bump: bool) -> tuple[float, float]:
        p = self.p
        self._stuck_escape(t)
        a = self._avoid(t, s, bump) or self._peer_avoid(t)
        if a is not None:
            return a
        if not self.has_pose:
            return p.v_slow, 0.0
        err = wrap_angle(math.atan2(goal[1] - self.y, goal[0] - self.x) - self.th)
        w = max(-p.w_max, min(p.w_max, p.k_heading * err))
        v = p.v_cruise * max(0.0, math.cos(err)) if abs(err) < math.pi / 2 else 0.0
        return v, w

    # ================================================================ misc
    def _event(self, t: float, name: str, condition: str | None, behaviour: str | None, **kw) -> None:
        ev = {"stamp": float(t), "robot": self.id, "event": name, "condition": condition, "behaviour": behaviour}
        ev.update(kw)
        self._events.append(ev)
