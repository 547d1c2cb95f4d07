"""The shipped scenarios under 30 % bursty loss and 100 ms delay both ways, event-triggered
against periodic (the numbers quoted in docs/fleet.md). Run: python examples/fleet_lossy.py"""

import etnav
from etnav import Network, load_scenario

for name in ["warehouse20_open", "scale1000"]:  # warehouse20_open: the open-floor missions
    sc = load_scenario(name)
    net = Network.lossy(0.3, 0.1).with_(capacity=sc.network.capacity)
    for label, trig in [("event", None), ("periodic", etnav.Periodic())]:
        fr = sc.run(network=net) if trig is None else sc.run(network=net, trigger=trig)
        s = fr.summary()
        print(f"{name:16s} {label:9s} completed {s['completed']}/{s['robots']}  "
              f"fleet time {s['time_s']:.1f} s  mean mission {s['mean_mission_s']:.1f} s  "
              f"messages {s['messages']}  watchdog stops {s['watchdog_stops']}")
