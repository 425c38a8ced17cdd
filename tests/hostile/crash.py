"""Crashes mid-run with a traceback."""


def update_map(step: int) -> float:
    return 1 / (3 - step)


for step in range(5):
    print(f"step {step}: {update_map(step):.3f}", flush=True)
