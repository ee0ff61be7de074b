# Workers: stateless, as many as there are cores to spare. SIGTERM stops leasing and reports the
# matches in hand (a planner match takes a core about 6 s; the grace period covers a full round).
apiVersion: apps/v1
kind: Deployment
metadata:
  name: tt-league-worker
spec:
  replicas: 4
  selector:
    matchLabels: { app: tt-league-worker }
  template:
    metadata:
      labels: { app: tt-league-worker }
      annotations: { prometheus.io/scrape: "true", prometheus.io/port: "9101", prometheus.io/path: /metrics }
    spec:
      terminationGracePeriodSeconds: 120
      securityContext: { runAsUser: 10001 }
      containers:
        - name: worker
          image: tt-league:latest
          command: ["worker", "--coordinator", "http://tt-league:50051", "--slots", "0", "--metrics", "0.0.0.0:9101"]
          ports:
            - { name: metrics, containerPort: 9101 }
          env:
            - name: LEAGUE_WORKER_TOKEN
              valueFrom: { secretKeyRef: { name: tt-league-tokens, key: worker } }
          resources:
            requests: { cpu: "4", memory: 2Gi }
