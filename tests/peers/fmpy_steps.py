"""FMPy's bare doStep loop on an FMI 2.0 CS FMU: prints steps per second.

usage: fmpy_steps.py FMU STEPS
"""
import sys
import time

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave


def main():
    path, steps = sys.argv[1], int(sys.argv[2])
    md = read_model_description(path)
    unzipped = extract(path)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bench")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    h, t = 1e-3, 0.0
    start = time.perf_counter()
    for _ in range(steps):
        fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        t += h
    elapsed = time.perf_counter() - start
    fmu.terminate()
    fmu.freeInstance()
    print(f"{steps / elapsed:.0f}")


if __name__ == "__main__":
    main()
