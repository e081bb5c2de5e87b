<!-- A glass triangle-mesh torus (4096 triangles, interpolated analytic normals) in front of a striped wall. -->
<scene version="3.0.0">
    <default name="spp" value="16"/>
    <default name="width" value="480"/>
    <default name="height" value="320"/>
    <default name="max_depth" value="5"/>

    <integrator type="whitted">
        <integer name="max_depth" value="$max_depth"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="40"/>
        <transform name="to_world">
            <lookat origin="0, 1.2, 4.5" target="0, 0, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="stratified">
            <integer name="sample_count" value="$spp"/>
            <boolean name="jitter" value="false"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="$width"/>
            <integer name="height" value="$height"/>
            <rfilter type="box"/>
            <string name="component_format" value="float32"/>
        </film>
    </sensor>
    <bsdf type="diffuse" id="stripe_light"><rgb name="reflectance" value="0.85, 0.85, 0.8"/></bsdf>
    <bsdf type="diffuse" id="stripe_dark"><rgb name="reflectance" value="0.1, 0.15, 0.5"/></bsdf>
    <bsdf type="diffuse" id="floor_grey"><rgb name="reflectance" value="0.6, 0.6, 0.6"/></bsdf>
    <shape type="rectangle" id="wall_stripe0">
        <transform name="to_world"><matrix value="0.333333 0 0 -3.66667   0 2 0 1   0 0 1 -3   0 0 0 1"/></transform>
        <ref id="stripe_light"/>
    </shape>
    <shape type="rectangle" id="wall_stripe1">
        <transform name="to_world"><matrix value="0.333333 0 0 -3   0 2 0 1   0 0 1 -3   0 0 0 1"/></transform>
        <ref id="stripe_dark"/>
    </shape>
    <shape type="rectangle" id="wall_stripe2">
        <transform name="to_world"><matrix value="0.333333 0 0 -2.33333   0 2 0 1   0 0 1 -3   0 0 0 1"/></transform>
        <ref id="stripe_light"/>
    </shape>
    <shape type="rectangle" id="wall_stripe3">
        <transform name="to_world"><matrix value="0.333333 0 0 -1.66667   0 2 0 1   0 0 1 -3   0 0 0 1"/></transform>
        <ref id="stripe_dark"/>
    </shape>
    <shape type="rectangle" id="wall_stripe4">
        <transform name="to_world"><matrix value="0.333333 0 0 -1   0 2 0 1   0 0 1 -3   0 0 0 1"/></transform>
        <ref id="stripe_light"/>
    </shape>
    <shape type="rectangle" id="wall_stripe5">
        <transform name="to_world"><matrix value="0.333333 0 0 -0.333333   0 2 0 1   0 0 1 -3   0 0 0 1"/></transform>
        <ref id="stripe_dark"/>
    </shape>
    <shape type="rectangle" id="wall_stripe6">
        <transform name="to_world"><matrix value="0.333333 0 0 0.333333   0 2 0 1   0 0 1 -3   0 0 0 1"/></transform>
        <ref id="stripe_light"/>
    </shape>
    <shape type="rectangle" id="wall_stripe7">
        <transform name="to_world"><matrix value="0.333333 0 0 1   0 2 0 1   0 0 1 -3   0 0 0 1"/></transform>
        <ref id="stripe_dark"/>
    </shape>
    <shape type="rectangle" id="wall_stripe8">
        <transform name="to_world"><matrix value="0.333333 0 0 1.66667   0 2 0 1   0 0 1 -3   0 0 0 1"/></transform>
        <ref id="stripe_light"/>
    </shape>
    <shape type="rectangle" id="wall_stripe9">
        <transform name="to_world"><matrix value="0.333333 0 0 2.33333   0 2 0 1   0 0 1 -3   0 0 0 1"/></transform>
        <ref id="stripe_dark"/>
    </shape>
    <shape type="rectangle" id="wall_stripe10">
        <transform name="to_world"><matrix value="0.333333 0 0 3   0 2 0 1   0 0 1 -3   0 0 0 1"/></transform>
        <ref id="stripe_light"/>
    </shape>
    <shape type="rectangle" id="wall_stripe11">
        <transform name="to_world"><matrix value="0.333333 0 0 3.66667   0 2 0 1   0 0 1 -3   0 0 0 1"/></transform>
        <ref id="stripe_dark"/>
    </shape>
    <shape type="rectangle" id="floor">   <!-- y = -1, normal +y -->
        <transform name="to_world"><matrix value="4 0 0 0   0 0 1 -1   0 -4 0 -0.5   0 0 0 1"/></transform>
        <ref id="floor_grey"/>
    </shape>
    <shape type="obj" id="torus">
        <string name="filename" value="meshes/torus.obj"/>
        <transform name="to_world">
            <rotate x="1" angle="60"/>
            <translate x="0" y="0.1" z="0"/>
        </transform>
        <bsdf type="dielectric"><float name="int_ior" value="1.5"/><float name="ext_ior" value="1.0"/></bsdf>
    </shape>
    <emitter type="point">
        <point name="position" x="2" y="3" z="3"/>
        <rgb name="intensity" value="20, 20, 20"/>
    </emitter>
    <emitter type="point">
        <point name="position" x="-3" y="2" z="1"/>
        <rgb name="intensity" value="8, 8, 8"/>
    </emitter>
    <emitter type="constant">
        <rgb name="radiance" value="0.05, 0.05, 0.08"/>
    </emitter>
</scene>
