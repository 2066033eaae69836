"""Device drivers and their simulators, behind small interfaces.

``hardware.powercube`` speaks the Schunk/amtec PowerCube CAN protocol through python-can and
provides a simulated PowerCube arm on the same protocol; ``hardware.masters`` holds the master
devices (the Phantom Omni via OpenHaptics, a simulated Omni, replay of a recording).
"""
