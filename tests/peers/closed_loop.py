"""Closes the loop of two FMUs in a peer tool: the controller FMU against the pendulum FMU,
one communication step h per sample, and writes t, theta_dot, theta, u as CSV.

usage: closed_loop.py fmpy|cosim CONTROLLER.fmu PENDULUM.fmu OUT.csv STEP STOP THETA_DOT0 THETA0

Each sample k at t = k h: the pendulum's outputs (theta_dot, theta and theta_ddot at the command
it holds) feed the controller's inputs x_*, xdot_* and u_applied; the controller steps from t to
t + h and its output u is set on the pendulum, which then steps from t to t + h. This is the
order of a lock-step HIL run and of `hil simulate`.
"""
import sys

STEP = 0.001


def fmpy_slave(path, name):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave

    md = read_model_description(path)
    kwargs = dict(unzipDirectory=extract(path), modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    refs = {v.name: v.valueReference for v in md.modelVariables}
    if md.fmiVersion.startswith("2"):
        slave = FMU2Slave(guid=md.guid, **kwargs)
        slave.instantiate()
        slave.setupExperiment(startTime=0.0)
        return slave, refs, slave.getReal, slave.setReal, lambda t, h: slave.doStep(t, h), slave.enterInitializationMode
    slave = FMU3Slave(guid=md.guid, **kwargs)
    slave.instantiate()
    return (slave, refs, slave.getFloat64, slave.setFloat64, lambda t, h: slave.doStep(t, h),
            lambda: slave.enterInitializationMode(startTime=0.0))


def with_fmpy(controller, pendulum, step, stop, x0):
    c, cref, cget, cset, cstep, cinit = fmpy_slave(controller, "controller")
    p, pref, pget, pset, pstep, pinit = fmpy_slave(pendulum, "pendulum")
    pinit()
    pset([pref["theta_dot_start"], pref["theta_start"]], list(x0))
    p.exitInitializationMode()
    cinit()
    c.exitInitializationMode()
    rows, applied = [], 0.0
    for k in range(int(round(stop / step)) + 1):
        t = k * step
        thd, th, thdd = pget([pref["theta_dot"], pref["theta"], pref["theta_ddot"]])
        names = ["x_theta_dot", "x_theta", "xdot_theta_dot", "xdot_theta", "u_applied"]
        cset([cref[n] for n in names], [thd, th, thdd, thd, applied])
        cstep(t, step)
        (u,) = cget([cref["u"]])
        rows.append((t, thd, th, u))
        pset([pref["u"]], [u])
        pstep(t, step)
        applied = u
    return rows


def cosim_one(path, name):
    """A libcosim execution of one FMU, with an override manipulator and a last-value observer."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave
    from fmpy import read_model_description

    execution = CosimExecution.from_step_size(step_size=int(round(STEP * 1e9)))
    index = execution.add_local_slave(local_slave=CosimLocalSlave(fmu_path=path, instance_name=name))
    manipulator = CosimManipulator.create_override()
    execution.add_manipulator(manipulator=manipulator)
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer=observer)
    refs = {v.name: v.valueReference for v in read_model_description(path).modelVariables}
    return execution, index, refs, manipulator, observer


def initial_acceleration(pendulum, x0):
    """theta_ddot at t = 0 with u = 0, read once through FMPy: libcosim's observer holds no
    values before its first step, and the controller's first sample needs it."""
    p, pref, pget, pset, _, pinit = fmpy_slave(pendulum, "pendulum-t0")
    pinit()
    pset([pref["theta_dot_start"], pref["theta_start"]], list(x0))
    p.exitInitializationMode()
    (thdd,) = pget([pref["theta_ddot"]])
    return thdd


def with_cosim(controller, pendulum, step, stop, x0):
    """libcosim runs each FMU in an execution of its own; the loop passes the values between
    them in the order above (libcosim's fixed-step algorithm steps connected FMUs side by side,
    which would delay the command by one step)."""
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    log_output_level(CosimLogLevel.WARNING)
    ce, c, cref, cman, cobs = cosim_one(controller, "controller")
    pe, p, pref, pman, pobs = cosim_one(pendulum, "pendulum")
    pe.real_initial_value(slave_index=p, variable_reference=pref["theta_dot_start"], value=x0[0])
    pe.real_initial_value(slave_index=p, variable_reference=pref["theta_start"], value=x0[1])
    inputs = [cref[n] for n in ["x_theta_dot", "x_theta", "xdot_theta_dot", "xdot_theta", "u_applied"]]
    (thd, th), thdd, applied = x0, initial_acceleration(pendulum, x0), 0.0
    rows = []
    for k in range(int(round(stop / step)) + 1):
        values = [thd, th, thdd, thd, applied]
        if k == 0:
            for vr, v in zip(inputs, values):
                ce.real_initial_value(slave_index=c, variable_reference=vr, value=v)
        cman.slave_real_values(slave_index=c, variable_references=inputs, values=values)
        ce.step()
        (u,) = cobs.last_real_values(slave_index=c, variable_references=[cref["u"]])
        rows.append((k * step, thd, th, u))
        if k == 0:
            pe.real_initial_value(slave_index=p, variable_reference=pref["u"], value=u)
        pman.slave_real_values(slave_index=p, variable_references=[pref["u"]], values=[u])
        pe.step()
        thd, th, thdd = pobs.last_real_values(
            slave_index=p, variable_references=[pref["theta_dot"], pref["theta"], pref["theta_ddot"]])
        applied = u
    return rows


if __name__ == "__main__":
    tool, controller, pendulum, out = sys.argv[1:5]
    step, stop, thd0, th0 = map(float, sys.argv[5:9])
    STEP = step
    run = {"fmpy": with_fmpy, "cosim": with_cosim}[tool]
    rows = run(controller, pendulum, step, stop, (thd0, th0))
    with open(out, "w") as f:
        f.write("t,theta_dot,theta,u\n")
        for row in rows:
            f.write(",".join(repr(v) for v in row) + "\n")
