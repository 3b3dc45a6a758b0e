#!/usr/bin/env python3
"""ROS 2 over DDS, two processes on loopback in one DDS domain (docs/dds.md).

1. c3-teleop --bus sim --input replay:... with dds.enabled, and dds_probe listening: the
   discovered writers' topic and type names and QoS; joint_states / joint_commands message
   counts, rates and values against the telemetry CSV row by row; tf against c3-kin's FK;
   the hand targets against ik.csv; diagnostics.
2. c3-teleop --bus sim --input dds:hands, driven by dds_probe publishing a recording with
   hostile inputs (NaN, wrong frame id, non-unit quaternion, a second writer, a flood): the
   arms engage and follow, every hostile sample is rejected and counted, none reaches the
   RT task.
3. Bad dds settings and dds: specs are refused with the key and a non-zero exit.

Timing is never asserted in wall time: rates come from the messages' stamps, which are
the RT task's tick times (RT time), whatever the load of the host.

Usage: dds_test.py BIN_DIR DDS_PROBE SOURCE_DIR WORK_DIR
"""
import csv
import json
import math
import os
import shutil
import signal
import statistics
import subprocess
import sys
import time

BIN, PROBE, SRC, WORK = sys.argv[1:5]
REC = os.path.join(SRC, "data", "three-claps.v6.jsonl.gz")
FAILS = []

# Loopback only, unicast discovery: the test needs no multicast and leaves other hosts alone.
os.environ["CYCLONEDDS_URI"] = (
    "<CycloneDDS><Domain><General><Interfaces><NetworkInterface name=\"lo\"/></Interfaces>"
    "<AllowMulticast>false</AllowMulticast></General><Discovery>"
    "<ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>40</MaxAutoParticipantIndex>"
    "<Peers><Peer address=\"127.0.0.1\"/></Peers></Discovery></Domain></CycloneDDS>")
# Domains of their own, so that two runs of this test at once cannot see each other.
DOMAIN_A = 100 + os.getpid() % 60
DOMAIN_B = DOMAIN_A + 60

# The live settings of tests/teleop/cli_test.sh: a 1 ms RT period and a wide slip budget,
# so that a busy host cannot fault the run (the code path is the 100 us one).
LIVE = """[rt]
period_ms = 1.0
slip_max_consecutive = 1000
slip_max_per_second = 100000
feedback_timeout_ms = 200.0
[bus]
exchange_period_ticks = 3
"""


def check(name, cond, detail=""):
    print(("ok   " if cond else "FAIL ") + name + ("" if cond else "  " + str(detail)))
    if not cond:
        FAILS.append(name)


def read_csv(path):
    with open(path, newline="") as f:
        return list(csv.reader(f))[1:]


def joints(rows):
    """joint_states.csv rows -> [(stamp_ns, names, positions, velocities)]."""
    out = []
    for r in rows:
        n_name, n_pos, n_vel = int(r[2]), int(r[3]), int(r[4])
        names = r[5:5 + n_name]
        pos = [float(x) for x in r[5 + n_name:5 + n_name + n_pos]]
        vel = [float(x) for x in r[5 + n_name + n_pos:5 + n_name + n_pos + n_vel]]
        out.append((int(r[0]), names, pos, vel))
    return out


def telemetry(path):
    """telemetry.csv -> [(t_s, q_cmd[12], qd_cmd[12], q_act[12])] (left then right)."""
    with open(path, newline="") as f:
        rd = csv.reader(f)
        head = next(rd)
        idx = {k: i for i, k in enumerate(head)}
        cols = {w: [idx[f"{a}_{w}{j}"] for a in ("left", "right") for j in range(1, 7)]
                for w in ("q_cmd", "qd_cmd", "q_act")}
        rows = []
        for r in rd:
            rows.append((float(r[0]),) + tuple([float(r[i]) for i in cols[w]]
                                                for w in ("q_cmd", "qd_cmd", "q_act")))
    return rows


def same(a, b, tol=1e-7):
    # telemetry.csv prints %.9g: compare to that precision.
    return len(a) == len(b) and all(abs(x - y) <= tol * max(1.0, abs(y)) for x, y in zip(a, b))


def match_offsets(msgs, rows, pick):
    """For every message, the rows whose values equal it (looked up by the rounded sum of
    the values, and its neighbours). Returns (offsets from unique matches, messages with
    no matching row)."""
    def key(v):
        return round(sum(v) * 1e4)
    by_key = {}
    for r in rows:
        by_key.setdefault(key(pick(r)), []).append(r)
    offsets, unmatched = [], 0
    for stamp, _, pos, _ in msgs:
        k = key(pos)
        cands = [r for kk in (k - 1, k, k + 1) for r in by_key.get(kk, []) if same(pos, pick(r))]
        if not cands:
            unmatched += 1
        elif len(cands) == 1:
            offsets.append(stamp * 1e-9 - cands[0][0])
    return offsets, unmatched


def rows_at(rows, t_s, tol=60e-6):
    """The telemetry row at RT time t_s (ticks are 1 ms apart here), or None."""
    lo, hi = 0, len(rows)
    while lo < hi:
        mid = (lo + hi) // 2
        if rows[mid][0] < t_s:
            lo = mid + 1
        else:
            hi = mid
    for i in (lo - 1, lo):
        if 0 <= i < len(rows) and abs(rows[i][0] - t_s) <= tol:
            return rows[i]
    return None


def grid_rows(rows, period_s):
    """The RT times of the telemetry rows the bridge takes at `period_s`: the first row,
    then the first row at or after each point of a grid that keeps its phase
    (dds_publish.cpp). A busy host that delays RT ticks leaves fewer rows, and so fewer
    messages, than span / period."""
    out, due = [], None
    for r in rows:
        t = r[0]
        if due is None or t >= due - 5e-7:  # t_s has 100 ns resolution
            out.append(t)
            due = t + period_s if due is None else due + period_s * (
                math.floor((t - due + 5e-7) / period_s) + 1)
    return out


def spawn(args, out):
    return subprocess.Popen(args, stdout=out, stderr=subprocess.STDOUT)


def wait_for(path, timeout_s=30.0):
    end = time.monotonic() + timeout_s
    while time.monotonic() < end and not os.path.exists(path):
        time.sleep(0.05)
    return os.path.exists(path)


def ctl(sock, *cmd):
    p = subprocess.run([os.path.join(BIN, "c3-ctl"), "--socket", sock, "--timeout-ms", "10000",
                        *cmd], capture_output=True, text=True)
    try:
        return json.loads(p.stdout)
    except json.JSONDecodeError:
        return {"ok": False, "raw": p.stdout + p.stderr}


# --- 1. the state publisher ------------------------------------------------------------

def state_publisher():
    d = os.path.join(WORK, "publisher")
    os.makedirs(d)
    cfg = os.path.join(d, "dds.toml")
    with open(cfg, "w") as f:
        # safety_io on: the simulated node's state is a diagnostics status too; so are the
        # grippers (their valves on the node's outputs), in each arm's status.
        f.write(LIVE + '[safety_io]\nenabled = true\n[gripper]\nenabled = true\n' +
                f'[dds]\nenabled = true\ndomain_id = {DOMAIN_A}\nnamespace = "/c3test"\n')
    with open(os.path.join(d, "probe.out"), "w") as po:
        probe = spawn([PROBE, "listen", d, "--duration", "240", "--until-quiet", "3",
                       "--domain", str(DOMAIN_A), "--namespace", "/c3test"], po)
        time.sleep(1.0)
        tel = os.path.join(d, "tel.csv")
        with open(os.path.join(d, "teleop.out"), "w") as to:
            rc = subprocess.call([os.path.join(BIN, "c3-teleop"), "--config", cfg, "--bus", "sim",
                                  "--input", "replay:" + REC, "--servo-on", "--telemetry", tel,
                                  "--control-socket", os.path.join(d, "c3.sock"),
                                  "--duration", "200"], stdout=to, stderr=subprocess.STDOUT)
        check("publisher: c3-teleop with DDS on ends the replay with exit 0", rc == 0, rc)
        probe.wait(timeout=260)
    out = open(os.path.join(d, "teleop.out")).read()
    check("publisher: says DDS is on at start-up", "DDS on (domain" in out)
    check("publisher: engaged (Standby -> Teleop)", "Standby -> Teleop" in out)

    # Type names and QoS as the remote side discovers them (DCPSPublication).
    pubs = {r[0]: r[1:] for r in read_csv(os.path.join(d, "publications.csv"))}
    want = {"rt/c3test/joint_states": ["sensor_msgs::msg::dds_::JointState_", "1", "10"],
            "rt/c3test/joint_commands": ["sensor_msgs::msg::dds_::JointState_", "1", "10"],
            "rt/c3test/tf": ["tf2_msgs::msg::dds_::TFMessage_", "1", "100"],
            "rt/c3test/diagnostics": ["diagnostic_msgs::msg::dds_::DiagnosticArray_", "1", "10"],
            "rt/c3test/left_hand_target": ["geometry_msgs::msg::dds_::PoseStamped_", "1", "10"],
            "rt/c3test/right_hand_target": ["geometry_msgs::msg::dds_::PoseStamped_", "1", "10"]}
    for topic, w in want.items():
        check(f"publisher: discovered {topic} as {w[0]}, reliable, keep last {w[2]}",
              pubs.get(topic) == w, pubs.get(topic))

    rows = telemetry(tel)
    js = joints(read_csv(os.path.join(d, "joint_states.csv")))
    jc = joints(read_csv(os.path.join(d, "joint_commands.csv")))
    names = [f"{a}_joint_{j}" for a in ("left", "right") for j in range(1, 7)]
    check("joint_states: messages arrived", len(js) > 100, len(js))
    check("joint_states: the twelve joint names in order", all(m[1] == names for m in js + jc))
    check("joint_states: 12 positions, no velocity (measured)",
          all(len(m[2]) == 12 and len(m[3]) == 0 for m in js))
    check("joint_commands: 12 positions and 12 velocities",
          all(len(m[2]) == 12 and len(m[3]) == 12 for m in jc))
    # Rate: stamps are RT tick times; 250 Hz on a 1 ms tick is every 4th tick.
    for name, msgs in (("joint_states", js), ("joint_commands", jc)):
        stamps = [m[0] for m in msgs]
        dt = [(b - a) * 1e-9 for a, b in zip(stamps, stamps[1:])]
        check(f"{name}: stamps strictly increase", all(x > 0 for x in dt))
        med = statistics.median(dt)
        check(f"{name}: 250 Hz in RT time (median interval 4 ms)", abs(med - 0.004) < 1e-4, med)
    # Values: each message is one telemetry row (q_cmd and qd_cmd commanded, q_act measured),
    # and the stamps keep the rows' time differences: one clock offset for all, fixed from
    # the commanded messages while the arms move (each then matches one row only; the
    # simulated encoders hold a measured value over several ticks).
    offsets, unmatched = match_offsets(jc, rows, lambda r: r[1])
    check("joint_commands: every message equals a telemetry row", unmatched == 0, unmatched)
    _, unmatched = match_offsets(js, rows, lambda r: r[3])
    check("joint_states: every message equals a telemetry row", unmatched == 0, unmatched)
    check("joint_commands: enough moving messages to fix the clock offset", len(offsets) > 20,
          len(offsets))
    if offsets:
        spread = max(offsets) - min(offsets)
        check(f"joint_commands: one clock offset for all (spread {spread * 1e6:.1f} us)",
              spread < 20e-6, spread)
        off = statistics.median(offsets)
        for name, msgs, pick in (("joint_states", js, lambda r: r[3]),
                                 ("joint_commands", jc, lambda r: r[1])):
            bad = 0
            for stamp, _, pos, vel in msgs:
                r = rows_at(rows, stamp * 1e-9 - off)
                if r is None or not same(pos, pick(r)) or (vel and not same(vel, r[2])):
                    bad += 1
            check(f"{name}: the row at each stamp has its values (and qd_cmd)", bad == 0, bad)
            # None lost: every row on the grid from the first message received on (the
            # subscriber may match the writer a few messages after it started).
            first = msgs[0][0] * 1e-9 - off
            want = sum(1 for t in grid_rows(rows, 0.004) if t >= first - 5e-7)
            check(f"{name}: none lost ({len(msgs)} received, {want} rows on the grid)",
                  len(msgs) == want, (len(msgs), want))

    # tf: world -> <arm>_tool0_measured is kin's FK of the measured joints at that stamp.
    tf = read_csv(os.path.join(d, "tf.csv"))
    children = {r[2] for r in tf}
    check("tf: both arms' tool0_measured and hand_target frames",
          {"left_tool0_measured", "right_tool0_measured", "left_hand_target",
           "right_hand_target"} <= children, children)
    check("tf: every transform's parent is world", all(r[1] == "world" for r in tf))
    tf_stamps = sorted({int(r[0]) for r in tf})
    med = statistics.median([(b - a) * 1e-9 for a, b in zip(tf_stamps, tf_stamps[1:])])
    check("tf: 50 Hz in RT time", abs(med - 0.02) < 5e-4, med)
    # The measured joints at a tf stamp: the telemetry row at that RT time (the clock offset
    # of joint_commands), and the joint_states message with that stamp (the two rates keep
    # one grid).
    by_stamp = {m[0]: m for m in js}
    # From the first joint_states message on: each topic's reader matches its writer at its
    # own moment, so the first messages of one topic may predate the other's first.
    later = [r for r in tf if int(r[0]) >= js[0][0]]
    check("tf: every tf stamp is a joint_states stamp",
          later and all(int(r[0]) in by_stamp for r in later),
          sum(int(r[0]) not in by_stamp for r in later))
    checked = 0
    for r in tf[len(tf) // 2:]:
        row = rows_at(rows, int(r[0]) * 1e-9 - off) if offsets else None
        if r[2] != "left_tool0_measured" or row is None or checked >= 5:
            continue
        q = row[3][:6]
        fk = json.loads(subprocess.run([os.path.join(BIN, "c3-kin"), "fk"] +
                                       [repr(math.degrees(x)) for x in q],
                                       capture_output=True, text=True).stdout)
        p = [x * 1e-3 for x in fk["flange"]["position_mm"]]
        # The left base: world = RotX(pi) * base + (0, +separation / 2, 0), separation 0.6 m.
        world = (p[0], 0.3 - p[1], -p[2])
        err = max(abs(a - float(b)) for a, b in zip(world, r[3:6]))
        check(f"tf: left_tool0_measured at {r[0]} is c3-kin's FK (err {err:.1e} m)", err < 1e-6)
        checked += 1
    check("tf: FK checked on 5 messages", checked == 5, checked)

    # Hand targets: PoseStamped in the arm's base frame, the IK's desired TCP (ik.csv).
    tg = read_csv(os.path.join(d, "targets.csv"))
    ik = read_csv(os.path.join(d, "tel-ik.csv"))
    check("targets: both arms published", {r[0] for r in tg} == {"left", "right"})
    check("targets: frame <arm>_base_link", all(r[2] == r[0] + "_base_link" for r in tg))
    check("targets: unit quaternions",
          all(abs(math.sqrt(sum(float(x) ** 2 for x in r[6:10])) - 1) < 1e-9 for r in tg))
    want_xyz = {("left", tuple(round(float(x), 6) for x in r[6:9])) for r in ik if r[4] == "1"}
    got = [("left", tuple(round(float(x), 6) for x in r[3:6])) for r in tg if r[0] == "left"]
    check("targets: every left target is an IK row's desired TCP",
          got and all(g in want_xyz for g in got), len(got))

    # Diagnostics: the controller, both arms, the input and the bridge; Teleop seen.
    dg = read_csv(os.path.join(d, "diagnostics.csv"))
    check("diagnostics: controller, arms, input and dds statuses",
          {"c3/controller", "c3/left_arm", "c3/right_arm", "c3/input", "c3/dds"} <=
          {r[1] for r in dg})
    check("diagnostics: the Teleop state was reported",
          any(r[1] == "c3/controller" and r[3] == "Teleop" for r in dg))
    check("diagnostics: the bridge dropped nothing",
          all("dropped=0" in r for r in dg if r[1] == "c3/dds"))
    arms = [r for r in dg if r[1] in ("c3/left_arm", "c3/right_arm")]
    check("diagnostics: each arm's gripper, its command, source and the simulated jaws",
          arms and all(any(v in ("gripper=open", "gripper=closed") for v in r) and
                       any(v.startswith("gripper_source=") for v in r) and
                       any(v.startswith("gripper_closed_fraction=") for v in r) for r in arms),
          arms[:1])
    io = [r for r in dg if r[1] == "c3/safety_io"]
    check("diagnostics: the safety inputs, ok (the simulated node healthy)",
          io and all(r[3] == "ok" and "node=ok" in r and "estop=false" in r for r in io),
          io[:1])


# --- 2. hand input over DDS ------------------------------------------------------------

def dds_input():
    d = os.path.join(WORK, "input")
    os.makedirs(d)
    cfg = os.path.join(d, "in.toml")
    with open(cfg, "w") as f:
        f.write(LIVE + f'[dds]\ndomain_id = {DOMAIN_B}\n')
    sock = os.path.join(d, "c3.sock")
    with open(os.path.join(d, "teleop.out"), "w") as to:
        teleop = spawn([os.path.join(BIN, "c3-teleop"), "--config", cfg, "--bus", "sim",
                        "--input", "dds:hands", "--servo-on", "--control-socket", sock,
                        "--duration", "200"], to)
        check("input: control socket up", wait_for(sock))
        pub = subprocess.run([PROBE, "publish", REC, "--domain", str(DOMAIN_B), "--topic",
                              "hands", "--hostile"], capture_output=True, text=True, timeout=200)
        check("input: dds_probe published the recording", pub.returncode == 0, pub.stderr)
        sent = json.loads(pub.stdout) if pub.returncode == 0 else {}
        st = ctl(sock, "status")
        teleop.send_signal(signal.SIGTERM)
        rc = teleop.wait(timeout=60)
    out = open(os.path.join(d, "teleop.out")).read()
    check("input: c3-teleop exits 0 on SIGTERM", rc == 0, rc)
    check("input: the arms engaged from DDS hand poses", "Standby -> Teleop" in out, out[-500:])
    inp = st.get("input", {})
    dds = inp.get("dds", {})
    val = inp.get("validation", {})
    print("input status:", json.dumps({"sent": sent, "dds": dds, "validation": val,
                                       "published": inp.get("published")}))
    check("input: spec and state", inp.get("spec") == "dds:hands", inp.get("spec"))
    check("input: most frames published", inp.get("published", 0) >= 0.8 * sent.get("frames", 1),
          (inp.get("published"), sent.get("frames")))
    check("input: published = accepted by the validator",
          inp.get("published") == val.get("frames_accepted"))
    check("input: every wrong frame id counted", dds.get("wrong_frame") == sent.get("wrong_frame"),
          dds)
    check("input: every non-unit quaternion counted",
          dds.get("bad_orientation") == sent.get("bad_orientation"), dds)
    check("input: every sample of the second writer counted",
          dds.get("foreign_writer") == sent.get("foreign"), dds)
    check("input: no writer switch (the first writer stayed alive)",
          dds.get("writer_switches") == 0, dds)
    rej = inp.get("rejections", {})
    check("input: the NaN pose rejected by the validator (non_finite)",
          rej.get("non_finite", 0) >= 1, rej)
    check("input: the flood rejected by the validator (interval_too_short)",
          rej.get("interval_too_short", 0) >= 1, rej)
    sup = st.get("arms", {})
    nonfinite = [sup.get(a, {}).get("interventions", {}).get("non_finite_target", 0)
                 for a in ("left", "right")]
    check("input: nothing non-finite reached the RT task", nonfinite == [0, 0], nonfinite)
    check("input: the controller never faulted", len(st.get("faults", [1])) == 0 and
          st.get("state") != "Fault", st.get("state"))


# --- 3. refusals ---------------------------------------------------------------------

def refusals():
    d = os.path.join(WORK, "refusals")
    os.makedirs(d)
    teleop = os.path.join(BIN, "c3-teleop")
    bad = os.path.join(d, "bad.toml")
    with open(bad, "w") as f:
        f.write('[dds]\nenabled = true\nnamespace = "c3 cell"\n')
    p = subprocess.run([teleop, "--config", bad, "--bus", "sim", "--input", "replay:" + REC],
                       capture_output=True, text=True)
    check("refused: a bad namespace, exit 2 naming the line and key",
          p.returncode == 2 and "bad.toml:3: key 'dds.namespace'" in p.stderr, p.stderr)
    with open(bad, "w") as f:
        f.write('[dds]\nstate_qos = "fast"\n')
    p = subprocess.run([teleop, "--config", bad, "--print-config"], capture_output=True, text=True)
    check("refused: an unknown QoS profile, exit 2", p.returncode == 2 and "dds.state_qos" in p.stderr,
          p.stderr)
    p = subprocess.run([teleop, "--bus", "sim", "--input", "dds:"], capture_output=True, text=True)
    check("refused: dds: without a topic, exit 1", p.returncode == 1 and "dds needs a ROS topic" in
          p.stderr, p.stderr)
    p = subprocess.run([teleop, "--bus", "sim", "--input", "dds:9hands",
                        "--control-socket", os.path.join(d, "s.sock")],
                       capture_output=True, text=True)
    check("refused: dds: with a bad topic name, exit 3", p.returncode == 3 and
          "not a ROS topic" in p.stderr, p.stderr)


shutil.rmtree(WORK, ignore_errors=True)
os.makedirs(WORK)
state_publisher()
dds_input()
refusals()
if FAILS:
    print(f"{len(FAILS)} check(s) failed")
    sys.exit(1)
print("all checks passed")
