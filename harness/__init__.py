"""The harness: what runs missions from outside the vehicle's software. Campaigns on Dask (engine, campaign,
table, campaign_report, cli: `auv-campaign`) and the in-process lockstep harness (inproc). It may import
`sitl`, `drivers` and `configs`; `autopilot` only through harness.inproc (the in-process harness builds the
autopilot the daemon would); everything else starts the autopilot as a process."""
