"""Runs an FMU in a peer tool and writes t, theta, theta_dot as CSV.

usage: run_fmu.py fmpy|fmpy-me|fmpy-euler|cosim FMU OUT.csv STEP STOP THETA0 AMPLITUDE
The input is u(t_k) = AMPLITUDE * sin(t_k), held over each communication step. fmpy-me runs the
FMU's Model Exchange interface under FMPy's CVode at a relative tolerance of 1e-12, fmpy-euler
under FMPy's fixed-step forward Euler with step STEP, both with the input held at 0 (AMPLITUDE
must be 0).
"""
import math
import sys


def with_fmpy(fmu, step, stop, theta0, amplitude):
    import numpy as np
    from fmpy import simulate_fmu

    times = np.arange(0.0, stop + step / 2, step)
    signal = np.array([(t, amplitude * math.sin(t)) for t in times], dtype=[("time", np.float64), ("u", np.float64)])
    result = simulate_fmu(
        fmu,
        start_time=0.0,
        stop_time=stop,
        step_size=step,
        output_interval=step,
        start_values={"theta_start": theta0},
        input=signal,
        output=["theta", "theta_dot"],
    )
    return [(row["time"], row["theta"], row["theta_dot"]) for row in result]


def with_cosim(fmu, step, stop, theta0, amplitude):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    log_output_level(CosimLogLevel.WARNING)
    step_ns = int(round(step * 1e9))
    execution = CosimExecution.from_step_size(step_size=step_ns)
    index = execution.add_local_slave(local_slave=CosimLocalSlave(fmu_path=fmu, instance_name="pendulum"))
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer=observer)
    manipulator = CosimManipulator.create_override()
    execution.add_manipulator(manipulator=manipulator)
    execution.real_initial_value(slave_index=index, variable_reference=8, value=theta0)
    rows = []
    steps = int(round(stop / step))
    for k in range(steps + 1):
        t = k * step
        if k == 0:
            execution.real_initial_value(slave_index=index, variable_reference=3, value=0.0)
        manipulator.slave_real_values(slave_index=index, variable_references=[3], values=[amplitude * math.sin(t)])
        execution.step()
        theta, theta_dot = observer.last_real_values(slave_index=index, variable_references=[0, 1])
        rows.append((t + step, theta, theta_dot))
    return rows


def with_fmpy_me(fmu, step, stop, theta0, amplitude, solver="CVode"):
    from fmpy import simulate_fmu

    assert amplitude == 0.0, "the Model Exchange runs hold u = 0"
    tolerance = {"relative_tolerance": 1e-12} if solver == "CVode" else {"step_size": step}
    result = simulate_fmu(
        fmu,
        fmi_type="ModelExchange",
        solver=solver,
        start_time=0.0,
        stop_time=stop,
        output_interval=step,
        start_values={"theta_start": theta0},
        output=["theta", "theta_dot"],
        **tolerance,
    )
    return [(row["time"], row["theta"], row["theta_dot"]) for row in result]


def with_fmpy_euler(fmu, step, stop, theta0, amplitude):
    return with_fmpy_me(fmu, step, stop, theta0, amplitude, solver="Euler")


def main():
    tool, fmu, out, step, stop, theta0, amplitude = sys.argv[1:8]
    run = {"fmpy": with_fmpy, "fmpy-me": with_fmpy_me, "fmpy-euler": with_fmpy_euler, "cosim": with_cosim}[tool]
    rows = run(fmu, float(step), float(stop), float(theta0), float(amplitude))
    with open(out, "w") as f:
        f.write("t,theta,theta_dot\n")
        for t, a, b in rows:
            f.write(f"{float(t)!r},{float(a)!r},{float(b)!r}\n")


if __name__ == "__main__":
    main()
