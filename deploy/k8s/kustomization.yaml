# kubectl apply -k deploy/k8s   (after: bash deploy/make-farm-secrets.sh deploy/k8s/pki, or put
# your own certificates and token files there under the same names). deploy/README.md.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - coordinator.yaml
  - worker.yaml
  - hpa.yaml
  - pdb.yaml
images:
  - name: localhost/tilecast
    newName: localhost/tilecast
    newTag: latest
secretGenerator:
  - name: tilecast-coordinator
    files:
      - pki/ca.pem
      - pki/server.pem
      - pki/server.key
      - pki/users.json
      - pki/worker-tokens
  - name: tilecast-worker
    files:
      - pki/ca.pem
      - pki/join.token
