# mh123 as a decentralised team: no server; the three robots talk over a short-range radio mesh.
# The link follows the true distance (802.11g path loss at -10 dBm, exponent 5: 27 Mbit/s
# effective up close, slower and lossier farther out, out of range beyond ~4.3 m; MAC-like
# retransmission: 7 retries 20-100 ms apart, then the message is lost), so the team
# meets and loses itself as the robots move through the hall (about 8 contact changes per pair).
name: mh123_mesh
seed: 0
descriptor: student64
features: {window: 150, extra: 500}
keyframes: {policy: rate, rate_hz: 7}
odometry: {preset: vins-mono}
send: {policy: latest-only}
architecture: decentralised
mesh:
  link: "pathloss=wifi-80211g:tx-power=-10:exponent=5,2ms,reliable:retries=7:rto-init=20ms:rto-min=10ms:rto-max=100ms"
  range_m: null
robots:
  - {name: mh1, source: "synthetic:MH_01"}
  - {name: mh2, source: "synthetic:MH_02"}
  - {name: mh3, source: "synthetic:MH_03"}
