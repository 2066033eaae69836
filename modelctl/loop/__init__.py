"""The fixed-rate teleoperation loop of thesis Figure 5.1 and what it records.

master → strategy → smoothing → guard → arm, once per cycle, on one clock the loop owns
(:mod:`modelctl.loop.teleop`); settings (:mod:`.settings`), timing (:mod:`.timing`), the
run folder (:mod:`.runlog`), the causes of a halt (:mod:`.halt`).
"""
