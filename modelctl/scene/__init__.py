"""The task scene of thesis §4.6 and §9.1: the table, the wire stations, their wires."""
