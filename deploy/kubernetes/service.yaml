# Cluster-internal endpoints; expose gRPC/REST through a TLS-terminating ingress
# or mesh, and DICOM on the PACS network (README).
apiVersion: v1
kind: Service
metadata:
  name: fracrecond
  labels: {app.kubernetes.io/name: fracrecond}
spec:
  type: ClusterIP
  selector: {app.kubernetes.io/name: fracrecond}
  ports:
    - {name: grpc, port: 50051, targetPort: grpc, appProtocol: grpc}
    - {name: http, port: 8080, targetPort: http, appProtocol: http}
    - {name: dicom, port: 11112, targetPort: dicom}
