# dtfcn images: a build stage with the full toolchain, and a slim runtime
# stage with only the shared libraries. Both use deploy/install-deps.sh, so
# the container and the CI machine have the same packages.
FROM debian:bookworm-slim AS build
COPY deploy/install-deps.sh /src/deploy/install-deps.sh
RUN bash /src/deploy/install-deps.sh
COPY . /src
RUN cmake -S /src -B /build -G Ninja -DCMAKE_BUILD_TYPE=Release -DDTFCN_BUILD_TESTS=OFF \
 && cmake --build /build \
 && cmake --install /build --prefix /opt/dtfcn

FROM debian:bookworm-slim
COPY deploy/install-deps.sh /tmp/install-deps.sh
RUN bash /tmp/install-deps.sh --runtime && rm -rf /var/lib/apt/lists/* /tmp/install-deps.sh \
 && useradd --system --uid 10001 --home /var/lib/dtfcn --create-home dtfcn
COPY --from=build /opt/dtfcn /opt/dtfcn
ENV PATH=/opt/dtfcn/bin:$PATH
USER dtfcn
WORKDIR /var/lib/dtfcn
# gRPC and Prometheus /metrics of dtfcn-server (8500, 9090) and of
# dtfcn-trainer (8501, 9091; run it with --entrypoint dtfcn-trainer). The
# model repository and the datasets are mounted volumes.
EXPOSE 8500 9090 8501 9091
ENTRYPOINT ["dtfcn-server"]
CMD ["--model_repository=/models", "--host=0.0.0.0", "--port=8500", "--metrics_port=9090"]
