"""FMPy's own loops on the project's FMI 2.0 FMU: prints steps per second.

usage: fmpy_steps.py cs|me FMU STEPS
  cs: the bare doStep loop of the Co-Simulation interface, h = 1 ms.
  me: the Model Exchange interface driven by RK4 like plant-sim's: per step four (setTime,
      setContinuousStates, getDerivatives) through FMPy's ctypes wrappers, then
      fmi2CompletedIntegratorStep.
"""
import sys
import time
from ctypes import POINTER, c_double

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Model, FMU2Slave


def initialized(fmu):
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    return fmu


def co_simulation(md, unzipped, steps):
    fmu = initialized(FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bench"))
    h, t = 1e-3, 0.0
    start = time.perf_counter()
    for _ in range(steps):
        fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        t += h
    return fmu, time.perf_counter() - start


def model_exchange(md, unzipped, steps):
    import numpy as np

    fmu = initialized(FMU2Model(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.modelExchange.modelIdentifier, instanceName="bench"))
    fmu.newDiscreteStates()
    fmu.enterContinuousTimeMode()
    nx = len(md.derivatives)
    x, probe, dx = np.zeros(nx), np.zeros(nx), np.zeros(nx)
    ptr = lambda a: a.ctypes.data_as(POINTER(c_double))
    px, pprobe, pdx = ptr(x), ptr(probe), ptr(dx)
    fmu.getContinuousStates(px, nx)

    def f(t, pstate):
        fmu.setTime(t)
        fmu.setContinuousStates(pstate, nx)
        fmu.getDerivatives(pdx, nx)
        return dx.copy()

    h, t = 1e-3, 0.0
    start = time.perf_counter()
    for _ in range(steps):
        k1 = f(t, px)
        probe[:] = x + h / 2 * k1
        k2 = f(t + h / 2, pprobe)
        probe[:] = x + h / 2 * k2
        k3 = f(t + h / 2, pprobe)
        probe[:] = x + h * k3
        k4 = f(t + h, pprobe)
        x[:] = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        t += h
        fmu.setTime(t)
        fmu.setContinuousStates(px, nx)
        fmu.completedIntegratorStep()
    return fmu, time.perf_counter() - start


def main():
    mode, path, steps = sys.argv[1], sys.argv[2], int(sys.argv[3])
    md = read_model_description(path)
    run = {"cs": co_simulation, "me": model_exchange}[mode]
    fmu, elapsed = run(md, extract(path), steps)
    fmu.terminate()
    fmu.freeInstance()
    print(f"{steps / elapsed:.0f}")


if __name__ == "__main__":
    main()
