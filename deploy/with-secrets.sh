#!/bin/sh
# Exports each token file that Docker or Compose secrets mount under /run/secrets as the
# environment variable the binaries read, then runs the command: tokens never appear in a
# command line, a compose file or `docker inspect`.
set -eu
for pair in league_worker_token:LEAGUE_WORKER_TOKEN league_learner_token:LEAGUE_LEARNER_TOKEN \
            league_admin_token:LEAGUE_ADMIN_TOKEN; do
    file="/run/secrets/${pair%%:*}"
    if [ -r "$file" ]; then
        export "${pair#*:}=$(cat "$file")"
    fi
done
exec "$@"
