# The three bearer tokens (at least 16 bytes each, all different; the coordinator refuses the
# examples). Create the real one without a file:
#   kubectl create secret generic tt-league-tokens \
#     --from-literal=worker=$(openssl rand -hex 16) --from-literal=learner=$(openssl rand -hex 16) \
#     --from-literal=admin=$(openssl rand -hex 16)
apiVersion: v1
kind: Secret
metadata:
  name: tt-league-tokens
type: Opaque
stringData:
  worker: replace-with-32-hex-digits-0001
  learner: replace-with-32-hex-digits-0002
  admin: replace-with-32-hex-digits-0003
