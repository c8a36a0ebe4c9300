"""Research scripts behind the shipped numbers (the testbed search, the estimates study); not part
of the wheel. The docs name the command that reruns each.
"""
