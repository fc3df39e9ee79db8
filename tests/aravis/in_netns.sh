#!/bin/bash
# Runs a command in a fresh network namespace with only loopback up: the Aravis tests' fake
# GigE Vision cameras bind UDP 3956 on 127.0.0.1 and the broadcast address; nothing leaves it.
set -euo pipefail
exec unshare -n bash -c 'ip link set lo up && exec "$@"' in_netns "$@"
