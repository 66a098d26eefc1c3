"""The machine a benchmark runs on: CPUs, load, versions (ROS-free)."""

import os
import platform

import numpy as np


def machine_info() -> dict[str, object]:
    """
    Describe the machine a benchmark runs on.

    :return: CPU count (usable by this process and total), CPU model from /proc/cpuinfo, load
        averages, and Python, numpy and platform versions.
    """
    model = 'unknown'
    try:
        with open('/proc/cpuinfo', encoding='utf-8') as cpuinfo:
            for line in cpuinfo:
                if line.startswith('model name'):
                    model = line.split(':', 1)[1].strip()
                    break
    except OSError:
        model = platform.processor() or 'unknown'
    try:
        nproc = len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        nproc = os.cpu_count() or 1
    try:
        load = [round(v, 2) for v in os.getloadavg()]
    except OSError:
        load = []
    return {'nproc': nproc, 'cpu_count': os.cpu_count(), 'cpu_model': model,
            'load_average': load, 'python': platform.python_version(),
            'numpy': np.__version__, 'platform': platform.platform()}
