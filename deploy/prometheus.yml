# Prometheus for the compose file's `observe` profile: the coordinator's /metrics on its
# dashboard port and every worker replica's --metrics port (found by DNS).
global:
  scrape_interval: 15s
scrape_configs:
  - job_name: coordinator
    static_configs:
      - targets: ["coordinator:8080"]
  - job_name: workers
    dns_sd_configs:
      - names: ["worker"]
        type: A
        port: 9101
