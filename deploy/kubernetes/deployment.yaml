# The single-node embedded default: one replica (the SQLite job store and the
# artifact tree live on one ReadWriteOnce volume), replaced with Recreate so two
# pods never open the same database. Probes use the standard gRPC health service
# (Kubernetes' built-in gRPC probe, 1.24+; it speaks plaintext, see README for TLS).
apiVersion: apps/v1
kind: Deployment
metadata:
  name: fracrecond
  labels: {app.kubernetes.io/name: fracrecond}
spec:
  replicas: 1
  strategy: {type: Recreate}
  selector:
    matchLabels: {app.kubernetes.io/name: fracrecond}
  template:
    metadata:
      labels: {app.kubernetes.io/name: fracrecond}
    spec:
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile: {type: RuntimeDefault}
      terminationGracePeriodSeconds: 30  # SIGTERM: running jobs stop and resume at the next start
      containers:
        - name: fracrecond
          image: fracrecon/fracrecond:latest  # built from the Dockerfile; push to your registry
          imagePullPolicy: IfNotPresent
          env:
            - {name: FRACRECON_CONFIG, value: /etc/fracrecon/config.json}
          ports:
            - {name: grpc, containerPort: 50051, protocol: TCP}
            - {name: http, containerPort: 8080, protocol: TCP}
            - {name: dicom, containerPort: 11112, protocol: TCP}
          startupProbe:
            grpc: {port: 50051}
            periodSeconds: 2
            failureThreshold: 60  # resuming interrupted jobs may take a while
          readinessProbe:
            grpc: {port: 50051}
            periodSeconds: 10
          livenessProbe:
            grpc: {port: 50051}
            periodSeconds: 20
            timeoutSeconds: 5
            failureThreshold: 3
          resources:
            requests: {cpu: "2", memory: 4Gi}
            limits: {memory: 16Gi}  # above memory_budget_mib in the ConfigMap
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities: {drop: [ALL]}
          volumeMounts:
            - {name: data, mountPath: /var/lib/fracrecon}
            - {name: config, mountPath: /etc/fracrecon, readOnly: true}
            - {name: tmp, mountPath: /tmp}
      volumes:
        - name: data
          persistentVolumeClaim: {claimName: fracrecond-data}
        - name: config
          configMap: {name: fracrecond-config}
        - name: tmp
          emptyDir: {}
