# The coordinator: one replica (one SQLite file), its database on a persistent volume, gRPC
# health probes (SERVING while the store can write), and a SIGTERM drain within the grace period.
# The dashboard and Prometheus /metrics are on port 8080 (`kubectl port-forward svc/tt-league
# 8080` to browse it); the pod's annotations ask Prometheus to scrape it.
apiVersion: v1
kind: Service
metadata:
  name: tt-league
spec:
  selector: { app: tt-league-coordinator }
  ports:
    - { name: grpc, port: 50051, targetPort: 50051 }
    - { name: http, port: 8080, targetPort: 8080 }
---
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: tt-league-coordinator
spec:
  serviceName: tt-league
  replicas: 1
  selector:
    matchLabels: { app: tt-league-coordinator }
  template:
    metadata:
      labels: { app: tt-league-coordinator }
      annotations: { prometheus.io/scrape: "true", prometheus.io/port: "8080", prometheus.io/path: /metrics }
    spec:
      terminationGracePeriodSeconds: 60
      securityContext: { runAsUser: 10001, fsGroup: 10001 }
      containers:
        - name: coordinator
          image: tt-league:latest
          command: ["league", "serve", "--config", "/etc/tt-league/league.toml", "--listen", "0.0.0.0:50051", "--db", "/var/lib/tt-league/league.sqlite", "--http", "0.0.0.0:8080"]
          ports:
            - { name: grpc, containerPort: 50051 }
            - { name: http, containerPort: 8080 }
          env:
            - name: LEAGUE_WORKER_TOKEN
              valueFrom: { secretKeyRef: { name: tt-league-tokens, key: worker } }
            - name: LEAGUE_LEARNER_TOKEN
              valueFrom: { secretKeyRef: { name: tt-league-tokens, key: learner } }
            - name: LEAGUE_ADMIN_TOKEN
              valueFrom: { secretKeyRef: { name: tt-league-tokens, key: admin } }
          readinessProbe:
            grpc: { port: 50051, service: tt.league.v1.LeagueService }
            periodSeconds: 5
          livenessProbe:
            grpc: { port: 50051 }
            periodSeconds: 20
            failureThreshold: 6
          resources:
            requests: { cpu: "1", memory: 1Gi }
          volumeMounts:
            - { name: data, mountPath: /var/lib/tt-league }
  volumeClaimTemplates:
    - metadata: { name: data }
      spec:
        accessModes: [ReadWriteOnce]
        resources:
          requests: { storage: 20Gi }
