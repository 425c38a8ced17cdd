"""Never returns: spins on the CPU forever."""

while True:
    pass
