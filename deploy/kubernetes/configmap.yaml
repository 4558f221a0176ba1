# fracrecond's config file (the keys of server/core/server_config.h). FRACRECON_*
# environment variables in the Deployment override it.
apiVersion: v1
kind: ConfigMap
metadata:
  name: fracrecond-config
  labels: {app.kubernetes.io/name: fracrecond}
data:
  config.json: |
    {
      "data_dir": "/var/lib/fracrecon",
      "grpc_host": "0.0.0.0",
      "grpc_port": 50051,
      "http_host": "0.0.0.0",
      "http_port": 8080,
      "allow_plaintext_remote": true,
      "max_jobs": 1,
      "memory_budget_mib": 12288,
      "max_file_mib": 256,
      "dicom_port": 11112,
      "dicom_ae_title": "FRACRECON",
      "dicom_allow": ["PACS"],
      "dicom_quiet_s": 30,
      "retention_days": 30
    }
