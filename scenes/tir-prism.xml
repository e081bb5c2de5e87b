<!-- A right-angle glass prism seen obliquely: total internal reflection at the hypotenuse and Fresnel near the critical angle. -->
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
            <lookat origin="-5, 2.2, 3" target="0.7, 0.7, 0" up="0, 1, 0"/>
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
    <bsdf type="diffuse" id="back_grey"><rgb name="reflectance" value="0.5, 0.45, 0.4"/></bsdf>
    <shape type="rectangle" id="floor_stripe0">
        <transform name="to_world"><matrix value="0.25 0 0 -3.75   0 0 1 -0.5   0 -4 0 0   0 0 0 1"/></transform>
        <ref id="stripe_light"/>
    </shape>
    <shape type="rectangle" id="floor_stripe1">
        <transform name="to_world"><matrix value="0.25 0 0 -3.25   0 0 1 -0.5   0 -4 0 0   0 0 0 1"/></transform>
        <ref id="stripe_dark"/>
    </shape>
    <shape type="rectangle" id="floor_stripe2">
        <transform name="to_world"><matrix value="0.25 0 0 -2.75   0 0 1 -0.5   0 -4 0 0   0 0 0 1"/></transform>
        <ref id="stripe_light"/>
    </shape>
    <shape type="rectangle" id="floor_stripe3">
        <transform name="to_world"><matrix value="0.25 0 0 -2.25   0 0 1 -0.5   0 -4 0 0   0 0 0 1"/></transform>
        <ref id="stripe_dark"/>
    </shape>
    <shape type="rectangle" id="floor_stripe4">
        <transform name="to_world"><matrix value="0.25 0 0 -1.75   0 0 1 -0.5   0 -4 0 0   0 0 0 1"/></transform>
        <ref id="stripe_light"/>
    </shape>
    <shape type="rectangle" id="floor_stripe5">
        <transform name="to_world"><matrix value="0.25 0 0 -1.25   0 0 1 -0.5   0 -4 0 0   0 0 0 1"/></transform>
        <ref id="stripe_dark"/>
    </shape>
    <shape type="rectangle" id="floor_stripe6">
        <transform name="to_world"><matrix value="0.25 0 0 -0.75   0 0 1 -0.5   0 -4 0 0   0 0 0 1"/></transform>
        <ref id="stripe_light"/>
    </shape>
    <shape type="rectangle" id="floor_stripe7">
        <transform name="to_world"><matrix value="0.25 0 0 -0.25   0 0 1 -0.5   0 -4 0 0   0 0 0 1"/></transform>
        <ref id="stripe_dark"/>
    </shape>
    <shape type="rectangle" id="floor_stripe8">
        <transform name="to_world"><matrix value="0.25 0 0 0.25   0 0 1 -0.5   0 -4 0 0   0 0 0 1"/></transform>
        <ref id="stripe_light"/>
    </shape>
    <shape type="rectangle" id="floor_stripe9">
        <transform name="to_world"><matrix value="0.25 0 0 0.75   0 0 1 -0.5   0 -4 0 0   0 0 0 1"/></transform>
        <ref id="stripe_dark"/>
    </shape>
    <shape type="rectangle" id="floor_stripe10">
        <transform name="to_world"><matrix value="0.25 0 0 1.25   0 0 1 -0.5   0 -4 0 0   0 0 0 1"/></transform>
        <ref id="stripe_light"/>
    </shape>
    <shape type="rectangle" id="floor_stripe11">
        <transform name="to_world"><matrix value="0.25 0 0 1.75   0 0 1 -0.5   0 -4 0 0   0 0 0 1"/></transform>
        <ref id="stripe_dark"/>
    </shape>
    <shape type="rectangle" id="floor_stripe12">
        <transform name="to_world"><matrix value="0.25 0 0 2.25   0 0 1 -0.5   0 -4 0 0   0 0 0 1"/></transform>
        <ref id="stripe_light"/>
    </shape>
    <shape type="rectangle" id="floor_stripe13">
        <transform name="to_world"><matrix value="0.25 0 0 2.75   0 0 1 -0.5   0 -4 0 0   0 0 0 1"/></transform>
        <ref id="stripe_dark"/>
    </shape>
    <shape type="rectangle" id="floor_stripe14">
        <transform name="to_world"><matrix value="0.25 0 0 3.25   0 0 1 -0.5   0 -4 0 0   0 0 0 1"/></transform>
        <ref id="stripe_light"/>
    </shape>
    <shape type="rectangle" id="floor_stripe15">
        <transform name="to_world"><matrix value="0.25 0 0 3.75   0 0 1 -0.5   0 -4 0 0   0 0 0 1"/></transform>
        <ref id="stripe_dark"/>
    </shape>
    <shape type="rectangle" id="back_wall">   <!-- x = 4, normal -x -->
        <transform name="to_world"><matrix value="0 0 -1 4   0 3 0 2.5   4 0 0 0   0 0 0 1"/></transform>
        <ref id="back_grey"/>
    </shape>
    <shape type="obj" id="prism">
        <string name="filename" value="meshes/prism.obj"/>
        <boolean name="face_normals" value="true"/>
        <transform name="to_world"><translate x="0" y="0" z="0"/></transform>
        <bsdf type="dielectric"><float name="int_ior" value="1.5"/><float name="ext_ior" value="1.0"/></bsdf>
    </shape>
    <emitter type="point">
        <point name="position" x="-3" y="4" z="2"/>
        <rgb name="intensity" value="30, 30, 30"/>
    </emitter>
    <emitter type="point">
        <point name="position" x="2" y="3" z="-3"/>
        <rgb name="intensity" value="15, 15, 15"/>
    </emitter>
    <emitter type="constant">
        <rgb name="radiance" value="0.1, 0.12, 0.15"/>
    </emitter>
</scene>
