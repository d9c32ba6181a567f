"""A plain-Python, one-trial reference of the closed loop of ``toothpbd.simulation.closed_loop``.

Written independently of the batched code, line by line from Sec 7-1 and the
module's documented rules, with scalar branching instead of masks; the tests
compare the two trajectory for trajectory.
"""

from __future__ import annotations

import math

import numpy as np

from toothpbd.simulation.closed_loop import (
    GRID,
    SIGNED_GRID,
    STOP_DIVERGED,
    STOP_REMOVED,
    STOP_TIME,
)


def interp(x: float, table: np.ndarray) -> float:
    return float(np.interp(x, GRID, table))


def trend_torque(tables, slope: float, floor: float) -> float:
    return max(tables.trend_a * slope + tables.trend_b, floor)


def simulate_one(models, cfg, slope_scale: float) -> dict:
    L, B = models.lingual, models.buccal
    dt = cfg.dt_s
    every = round(1.0 / (cfg.decision_hz * dt))
    dt_dec = every * dt
    steps = round(cfg.duration_s / dt)
    kp = cfg.stiffness_Nm_per_rad
    kv = 2.0 * cfg.damping_ratio * math.sqrt(kp * cfg.mass)
    plastic = models.jaw == "plastic"
    det = models.detector if (cfg.use_detector and not plastic) else None
    every_det = every
    if det is not None and det.rate_hz > 0:
        every_det = max(1, round(1.0 / (det.rate_hz * dt)))
    a_f = math.exp(-1.0 / (det.rate_hz * det.filter_tau_s)) if det is not None else 0.0

    theta = omega = integ = ref = fz = tau_env = 0.0
    side = 1.0
    start = 0.0
    half = cfg.plastic_phase1_goal_fraction
    goal = half * cfg.plastic_lingual_goal_rad if plastic else cfg.pig_lingual_goal_start_rad
    k_prim = 0
    dwell = 0.0
    phase = 1
    n_prim = n_lingual = 1
    plastic_entry = False
    pushes = 0 if plastic else (cfg.pig_bone_pushes if cfg.pig_bone_pushes is not None
                                else L.bone_pushes)
    bone = pushes >= 1
    slope_l = L.initial_slope * slope_scale
    slope_b = B.initial_slope * slope_scale
    slope_l0 = slope_l
    floor = cfg.max_torque_floor_Nm
    tmax_l, tmax_b = trend_torque(L, slope_l, floor), trend_torque(B, slope_b, floor)
    stop, stop_t, fired = STOP_TIME, cfg.duration_s, 0
    first_ult = first_fire = math.nan
    # the detector: the robot's causal filter, then the fall of the torque (one push)
    th_f = tq_f = th_in = tq_in = 0.0
    hist: list[float] = []
    hist_th: list[float] = []
    probe = None
    stiffest, plateau = 0.0, False
    peak, at_peak = -math.inf, 0.0
    flag = False
    # the watched push beyond the model's ultimate strength, and the tooth giving way there
    beyond_p = gave_p = False
    top = -math.inf
    beyond = beyond_stopped = gave_way = gave_way_stopped = 0
    gave_pushes = []    # (lingual push, stopped by the detector) of the pushes giving way
    out = {"theta": [], "ref": [], "torque": [], "fz": []}
    for k in range(steps):
        if det is not None and k % every_det == 0:
            th_f, tq_f = a_f * th_f + (1.0 - a_f) * th_in, a_f * tq_f + (1.0 - a_f) * tq_in
            th_in, tq_in = theta, tau_env
            hist.append(tq_f)
            hist_th.append(th_f)
            # the angle without the filter's lag (its exact inverse, one sample late)
            led_th = ((th_f - a_f * hist_th[-2]) / (1.0 - a_f) if len(hist_th) >= 2
                      else th_f)
            n = det.lead_samples
            led = tq_f
            if len(hist) > n:
                led = tq_f + det.lead_fraction * det.filter_tau_s * (tq_f - hist[-n - 1]) \
                    * det.rate_hz / n
            watching = side > 0 and theta > 0 and n_lingual > pushes and stop == STOP_TIME
            if not watching:
                probe, stiffest, plateau = None, 0.0, False
                peak = -math.inf
                beyond_p = gave_p = False
                top = -math.inf
            else:
                if probe is None:
                    probe, stiffest, plateau = (th_f, tq_f), 0.0, False
                elif th_f - probe[0] >= det.probe_rad:
                    local = (tq_f - probe[1]) / (th_f - probe[0])
                    stiffest = max(stiffest, local)
                    plateau = plateau or (stiffest > 0 and 0.0 <= local
                                          < det.plateau_fraction * stiffest
                                          and led >= (1.0 - det.drop_fraction) * peak)
                    probe = (th_f, tq_f)
                if led > peak:
                    peak, at_peak = led, led_th
                if plateau and led < (1.0 - det.drop_fraction) * peak \
                        and led_th >= at_peak + det.min_advance_rad:
                    flag = True
                inv_range_l = slope_l / (L.initial_slope_01 * tmax_l)
                beyond_p = beyond_p or theta * inv_range_l >= 1.0
                top = max(top, tau_env)
                gave_p = gave_p or (beyond_p and tau_env < (1.0 - det.drop_fraction) * top)
        if k % every == 0:
            lingual = side > 0
            dur = cfg.primitive_duration_s
            t_prim = k_prim * dt
            u = min(t_prim / dur, 1.0)
            shape = interp(u, L.reference if lingual else B.reference)
            target = start + (goal - start) * shape
            step_max = cfg.max_velocity_rad_s * dt_dec
            new_ref = min(max(target, ref - step_max), ref + step_max)
            ref = min(max(new_ref, -cfg.max_angle_rad), cfg.max_angle_rad)
            a01 = min(max(abs(theta) / max(abs(goal), cfg.goal_floor_rad), 0.0), 1.0)
            osc = interp(a01, L.fz if lingual else B.fz)
            loose = slope_l < cfg.loose_slope_ratio * slope_l0
            ramp = min(n_prim / cfg.fz_press_ramp_primitives, 1.0)
            trend = cfg.fz_pull_max_N if loose else cfg.fz_trend_min_N * ramp
            fz = min(max(trend + cfg.fz_oscillation_N * (2.0 * osc - 1.0), -cfg.max_fz_N),
                     cfg.max_fz_N)
            if abs(theta - goal) < cfg.goal_tolerance_rad and t_prim >= dur:
                dwell += dt_dec
            done = dwell >= cfg.dwell_s
            if det is not None:
                fire = flag and lingual and theta > 0 and n_lingual > pushes and not done
                if fire:
                    fired += 1
                    if math.isnan(first_fire):
                        first_fire = k * dt
                    done = True
                flag = False
                if done and lingual and beyond_p and stop == STOP_TIME:
                    beyond += 1
                    beyond_stopped += fire
                    gave_way += gave_p
                    gave_way_stopped += gave_p and fire
                    if gave_p:
                        gave_pushes.append((n_lingual, bool(fire)))
            if done:
                to_lingual = side < 0
                if to_lingual and plastic_entry:
                    slope_l *= L.slope_decay
                    slope_b *= B.slope_decay
                    tmax_l = trend_torque(L, slope_l, floor)
                    tmax_b = trend_torque(B, slope_b, floor)
                if plastic:
                    if to_lingual and n_lingual >= cfg.plastic_half_goal_primitives:
                        phase = max(phase, 2)
                    if to_lingual and loose:
                        phase = 3
                    lgoal = cfg.plastic_lingual_goal_rad * (1 if phase >= 2 else half)
                    bgoal = cfg.plastic_buccal_goal_rad * (1 if phase >= 2 else half)
                else:
                    if to_lingual and phase == 1 and plastic_entry:
                        phase = 2
                    dropped = slope_l < cfg.pig_phase3_slope_ratio * slope_l0
                    if to_lingual and phase == 2 and dropped:
                        phase = 3
                    last = start if side < 0 else goal
                    if to_lingual and phase != 2:
                        lgoal = min(last + cfg.pig_lingual_goal_growth_rad, cfg.max_angle_rad)
                    else:
                        lgoal = last
                    bgoal = cfg.pig_buccal_goal_rad
                new_goal = bgoal if side > 0 else lgoal
                start = min(goal, theta) if side > 0 else goal
                goal = new_goal
                if to_lingual:
                    n_lingual += 1
                    plastic_entry = False
                bone = bone and n_lingual <= pushes
                side = -side
                k_prim = 0
                dwell = 0.0
                n_prim += 1
            ended = False
            if slope_l < L.removal_slope:
                stop, stop_t, ended = STOP_REMOVED, k * dt, True
            elif not (math.isfinite(theta) and math.isfinite(omega)
                      and abs(theta) <= cfg.max_abs_theta_rad
                      and abs(omega) <= cfg.max_abs_omega_rad_s):
                stop, stop_t, ended = STOP_DIVERGED, k * dt, True
            out["theta"].append(theta)
            out["ref"].append(ref)
            out["torque"].append(tau_env)
            out["fz"].append(fz)
            if ended:
                break
        e = ref - theta
        integ = integ + e * dt
        tau_robot = kp * (ref + cfg.k_ph * e - cfg.k_vh * omega + cfg.k_i * integ - theta) \
            - kv * omega
        on_l = theta >= 0.0
        if on_l:
            inv_range = slope_l / (L.initial_slope_01 * tmax_l)
        else:
            inv_range = slope_b / (B.initial_slope_01 * tmax_b)
        x_raw = theta * inv_range
        x = min(max(x_raw, -1.0), 1.0)
        signed = np.concatenate([-B.reaction[::-1], L.reaction[1:]])
        shape = float(np.interp(x, SIGNED_GRID, signed))
        if abs(x_raw) >= 1.0:
            t = L if on_l else B
            if t.drop_slope_01 > 0:
                end = float(t.reaction[-1])
                fall = max(min(end, t.floor_01), end - t.drop_slope_01 * (abs(x_raw) - 1.0))
                shape = math.copysign(fall, x_raw)
        tau_env = shape * (tmax_l if on_l else tmax_b)
        if on_l and not bone and x_raw >= 1.0 and math.isnan(first_ult):
            first_ult = k * dt
        if bone and on_l:
            tau_env = cfg.pig_bone_stiffness_factor * slope_l * theta   # the hard bone
        if x > cfg.plastic_onset:
            plastic_entry = True
        omega = omega + (tau_robot - tau_env) * (1.0 / cfg.mass) * dt
        theta = theta + omega * dt
        k_prim += 1
    return {"stop": stop, "stop_time_s": stop_t, "primitives": n_prim, "fired": fired,
            "first_ultimate_s": first_ult, "first_fired_s": first_fire,
            "pushes_beyond": beyond, "pushes_beyond_stopped": beyond_stopped,
            "pushes_gave_way": gave_way, "pushes_gave_way_stopped": gave_way_stopped,
            "gave_way_pushes": gave_pushes,
            **{k: np.asarray(v) for k, v in out.items()}}
